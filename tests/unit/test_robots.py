"""Robot profiles against the G1 facts (docs/g1.md) and the recorder's layout."""

from __future__ import annotations

import numpy as np
import pytest

from dqaf_tui.robots import (
    EE_LENGTH,
    PROFILES,
    BodyPart,
    HandType,
    g1_profile,
    generic_profile,
    get_profile,
    profile_for_ee_length,
)

ARM_TABLE = [  # joint, left [lo, hi], right [lo, hi], velocity limit (docs/g1.md)
    ("ShoulderPitch", (-3.0892, 2.6704), (-3.0892, 2.6704), 37),
    ("ShoulderRoll", (-1.5882, 2.2515), (-2.2515, 1.5882), 37),
    ("ShoulderYaw", (-2.618, 2.618), (-2.618, 2.618), 37),
    ("Elbow", (-1.0472, 2.0944), (-1.0472, 2.0944), 37),
    ("WristRoll", (-1.972222, 1.972222), (-1.972222, 1.972222), 37),
    ("WristPitch", (-1.614430, 1.614430), (-1.614430, 1.614430), 22),
    ("WristYaw", (-1.614430, 1.614430), (-1.614430, 1.614430), 22),
]


@pytest.mark.parametrize(("name", "dim"), [
    ("g1_dex3", 28), ("g1_inspire", 26), ("g1_brainco", 26), ("g1_dex1", 16), ("g1_nohand", 14),
])
def test_dimensions_match_the_lerobot_conversion(name, dim):
    p = get_profile(name)
    assert p.dim == dim == len(p.joint_names) == len(set(p.joint_names))
    lo, hi = p.limits()
    assert lo.shape == hi.shape == (dim,) and (hi > lo).all()
    sizes = p.part_sizes()
    assert sizes[BodyPart.LEFT_ARM] == sizes[BodyPart.RIGHT_ARM] == 7
    assert sizes[BodyPart.LEFT_HAND] == sizes[BodyPart.RIGHT_HAND] == EE_LENGTH[p.hand]


def test_arm_limits_names_and_velocities():
    p = get_profile("g1_inspire")
    for part, side, k in ((BodyPart.LEFT_ARM, "Left", 1), (BodyPart.RIGHT_ARM, "Right", 2)):
        joints = p.parts[part]
        for j, row in zip(joints, ARM_TABLE, strict=True):
            assert j.name == f"k{side}{row[0]}"
            assert (j.lower, j.upper) == row[k] and j.velocity_limit == row[3]


def test_layout_order_and_inspire_names():
    p = get_profile("g1_inspire")
    names = p.joint_names
    assert names[0] == "kLeftShoulderPitch" and names[7] == "kRightShoulderPitch"
    assert names[14] == "kLeftHandPinky" and names[-1] == "kRightHandThumbRotation"
    sl = p.slices()
    assert [sl[b] for b in BodyPart] == [slice(0, 7), slice(7, 14), slice(14, 20), slice(20, 26)]
    np.testing.assert_array_equal(p.columns((BodyPart.RIGHT_ARM, BodyPart.LEFT_HAND)),
                                  np.r_[7:20])
    assert get_profile("g1_nohand").columns((BodyPart.LEFT_HAND,)).size == 0


def test_dex3_joint_order_and_limits():
    p = get_profile("g1_dex3")
    left = [(j.name, j.lower, j.upper) for j in p.parts[BodyPart.LEFT_HAND]]
    right = [(j.name, j.lower, j.upper) for j in p.parts[BodyPart.RIGHT_HAND]]
    assert [n for n, *_ in left] == [f"kLeftHand{s}" for s in (
        "Thumb0", "Thumb1", "Thumb2", "Middle0", "Middle1", "Index0", "Index1")]
    assert [n for n, *_ in right] == [f"kRightHand{s}" for s in (
        "Thumb0", "Thumb1", "Thumb2", "Index0", "Index1", "Middle0", "Middle1")]
    assert left[0][1:] == right[0][1:] == (-1.0472, 1.0472)
    assert left[2][1:] == (0.0, 1.7453) and right[2][1:] == (-1.7453, 0.0)
    assert left[3][1:] == left[5][1:] == (-1.5708, 0.0)
    assert left[4][1:] == left[6][1:] == (-1.7453, 0.0)
    assert right[3][1:] == right[5][1:] == (0.0, 1.5708)
    assert right[4][1:] == right[6][1:] == (0.0, 1.7453)


def _closure(name, part, q):
    return get_profile(name).hand_models[part].closure(np.atleast_2d(q))


@pytest.mark.parametrize(("name", "open_q", "closed_q"), [
    ("g1_inspire", [1.0] * 6, [0.0] * 6),
    ("g1_brainco", [0.0] * 6, [1.0] * 6),
    ("g1_dex1", [5.4], [0.0]),
])
@pytest.mark.parametrize("part", [BodyPart.LEFT_HAND, BodyPart.RIGHT_HAND])
def test_closure_conventions(name, open_q, closed_q, part):
    q = np.array([open_q, closed_q, np.add(open_q, closed_q) / 2])
    np.testing.assert_allclose(_closure(name, part, q), [0.0, 1.0, 0.5])


def test_dex3_closure_on_both_sides():
    p = get_profile("g1_dex3")
    for part in (BodyPart.LEFT_HAND, BodyPart.RIGHT_HAND):
        joints = p.parts[part]
        closed = [0.0, 0.0] + [j.lower if abs(j.lower) > abs(j.upper) else j.upper
                               for j in joints[2:]]
        q = np.array([[0.0] * 7, closed, np.array(closed) / 2])
        np.testing.assert_allclose(_closure("g1_dex3", part, q), [0.0, 1.0, 0.5])
        rotated = np.array([[0.9, 0.5] + [0.0] * 5])  # thumb rotation does not close
        np.testing.assert_allclose(_closure("g1_dex3", part, rotated), [0.0])
        wrong_way = -np.array([closed])  # bending past open clips at 0
        np.testing.assert_allclose(_closure("g1_dex3", part, wrong_way), [0.0])


def test_closure_keeps_nan_and_clips():
    c = _closure("g1_inspire", BodyPart.LEFT_HAND, [[np.nan] * 6, [1.5] * 6, [-0.5] * 6])
    assert np.isnan(c[0]) and c[1] == 0.0 and c[2] == 1.0
    with pytest.raises(ValueError, match="expects 6 joints"):
        _closure("g1_inspire", BodyPart.LEFT_HAND, [[0.5] * 7])


@pytest.mark.parametrize(("n", "hint", "name"), [
    (7, None, "g1_dex3"), (6, None, "g1_inspire"), (6, "g1_brainco", "g1_brainco"),
    (1, None, "g1_dex1"), (0, None, "g1_nohand"), (0, "g1_nohand", "g1_nohand"),
])
def test_profile_for_ee_length(n, hint, name):
    p = profile_for_ee_length(n, hint)
    assert p is PROFILES[name]


def test_profile_for_ee_length_errors():
    with pytest.raises(ValueError, match="no G1 hand records 3"):
        profile_for_ee_length(3)
    with pytest.raises(ValueError, match="expects 7 hand values per side, the recording has 6"):
        profile_for_ee_length(6, "g1_dex3")
    with pytest.raises(KeyError, match="unknown robot profile 'g1_x'"):
        get_profile("g1_x")


def test_profiles_are_hashable_and_equal_by_content():
    a, b = g1_profile(HandType.DEX3), get_profile("g1_dex3")
    assert a == b and hash(a) == hash(b)
    assert len({a, b, get_profile("g1_dex1")}) == 2
    assert get_profile("g1_inspire") != get_profile("g1_brainco")


def test_generic_profile():
    names = ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper"]
    p = generic_profile("so101", names, lower=np.zeros(6), upper=np.full(6, 2.0))
    assert p.part_sizes()[BodyPart.RIGHT_ARM] == 5 and p.part_sizes()[BodyPart.RIGHT_HAND] == 1
    assert p.joint_names == tuple(names) and p.dim == 6
    np.testing.assert_allclose(p.hand_models[BodyPart.RIGHT_HAND].closure(np.array([[1.0]])),
                               [0.5])
    unknown = generic_profile("x", ["a", "hand_close"])
    assert BodyPart.RIGHT_HAND not in unknown.hand_models
    assert np.isnan(unknown.limits()[0]).all() and not unknown.joints[0].has_limits
    hash(unknown)

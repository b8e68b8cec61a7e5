"""DataJsonTail: incremental parsing of a data.json prefix, fed from memory."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from dqaf_tui.simulate.recorder import frame_item, info_block
from dqaf_tui.sources.json_tail import DataJsonTail, _complete_utf8, _cut_short

GOAL = "把瓶子放进篮子里 ✓"


def _frame(i: int) -> dict:
    q = [0.1 * i + 0.01 * j for j in range(7)]
    return frame_item(i, {"color_0": f"colors/{i:06d}_color_0.jpg"},
                      {"left_arm": q, "right_arm": q, "left_ee": q[:6], "right_ee": q[:6]},
                      {"left_arm": q, "right_arm": q, "left_ee": q[:6], "right_ee": q[:6]})


def incremental(frames: list, ending: str = "\n]\n}") -> bytes:
    """The bytes of a v1.3+ recording, the way the recorder appends them."""
    text = {"goal": GOAL, "desc": "d", "steps": "s"}
    out = ('{\n"info": ' + json.dumps(info_block(30.0), indent=4) + ",\n"
           + '"text": ' + json.dumps(text, ensure_ascii=False, indent=4) + ",\n"
           + '"data": [\n')
    out += ",\n".join(f if isinstance(f, str) else json.dumps(f, ensure_ascii=False, indent=4)
                      for f in frames)
    return (out + ending).encode()


def at_once(frames: list) -> bytes:
    doc = {"info": info_block(30.0), "text": {"goal": GOAL}, "data": frames}
    return json.dumps(doc, ensure_ascii=False, indent=4).encode()


def tail() -> DataJsonTail:
    return DataJsonTail(Path("data.json"))


def feed_in_pieces(raw: bytes, cuts: list[int]) -> tuple[DataJsonTail, list[dict]]:
    t, out, done = tail(), [], 0
    for cut in [*cuts, len(raw)]:
        out += t.feed(raw[done:cut])
        done = max(done, cut)
    return t, out


def test_whole_document():
    raw = incremental([_frame(i) for i in range(3)])
    t = tail()
    frames = t.feed(raw)
    assert [f["idx"] for f in frames] == [0, 1, 2] and frames[2] == _frame(2)
    assert t.terminated and not t.broken and t.problems == [] and t.pending_chars == 0
    assert t.header["text"]["goal"] == GOAL and t.header["info"]["image"]["fps"] == 30.0
    assert t.frames_read == 3 and t.bytes_read == len(raw)


@pytest.mark.parametrize("layout", ["incremental", "at_once"])
def test_every_split_in_two_gives_the_same_frames(layout):
    frames = [_frame(i) for i in range(2)]
    raw = incremental(frames) if layout == "incremental" else at_once(frames)
    for cut in range(0, len(raw), 1 if layout == "incremental" else 3):
        t, out = feed_in_pieces(raw, [cut])
        assert out == frames, cut
        assert t.terminated and t.problems == [], (cut, t.problems)


def test_prefix_gives_the_complete_frames_only():
    frames = [_frame(i) for i in range(3)]
    raw = incremental(frames)
    ends = [raw.index(b"\n}", raw.index(f'"idx": {i},'.encode())) + 2 for i in range(3)]
    for cut in range(0, len(raw), 5):
        t = tail()
        out = t.feed(raw[:cut])
        assert len(out) == sum(e <= cut for e in ends), cut
        assert t.problems == [] and not t.broken and t.terminated == (cut == len(raw))


def test_at_once_layout_and_its_indent():
    frames = [_frame(i) for i in range(3)]
    t = tail()
    assert t.feed(at_once(frames)) == frames
    assert t._state.frame_indent == 8 and t.terminated


def test_rewards_ending_and_unknown_keys_after_the_data():
    raw = incremental([_frame(0)], ending='\n],\n"rewards": {\n    "success": true\n}\n}')
    t = tail()
    assert len(t.feed(raw)) == 1 and t.terminated and t.header["rewards"] == {"success": True}


def test_nan_literals_and_compact_frames():
    f1 = _frame(1)
    f1["states"]["left_arm"]["qpos"][0] = float("nan")
    f1["actions"]["left_arm"]["qpos"][0] = float("-inf")
    raw = incremental([_frame(0), f1, json.dumps(_frame(2)), _frame(3)])
    t = tail()
    out = t.feed(raw)
    assert [f["idx"] for f in out] == [0, 1, 2, 3] and t.problems == []
    assert math.isnan(out[1]["states"]["left_arm"]["qpos"][0])
    assert out[1]["actions"]["left_arm"]["qpos"][0] == -math.inf


@pytest.mark.parametrize("layout", ["incremental", "at_once"])
def test_malformed_frame_is_skipped_to_the_next_separator(layout):
    frames = [_frame(i) for i in range(4)]
    raw = incremental(frames) if layout == "incremental" else at_once(frames)
    broken = raw.replace(b'"idx": 1,\n', b'"idx": 1,, oops\n', 1)
    assert broken != raw
    t = tail()
    out = t.feed(broken)
    assert [f["idx"] for f in out] == [0, 2, 3] and t.terminated
    assert len(t.problems) == 1 and "malformed frame after the frame with idx 0" in t.problems[0]


def test_malformed_last_frame_before_the_end_of_the_array():
    raw = incremental([_frame(0), '{\n    "idx": 1 oops\n}'])
    t = tail()
    assert [f["idx"] for f in t.feed(raw)] == [0] and t.terminated
    assert len(t.problems) == 1


def test_entries_that_are_not_objects():
    raw = incremental([_frame(0), "123", "null", '"x"', _frame(1)])
    t, out = feed_in_pieces(raw, [raw.index(b"123") + 2])  # the number split in two
    assert [f["idx"] for f in out] == [0, 1]
    assert [p.split(" is a ")[1].split(",")[0] for p in t.problems] == ["int", "NoneType", "str"]


@pytest.mark.parametrize(("raw", "problem"), [
    (b"garbage", "is not a JSON object (its first character is not '{')"),
    (b'{"data": 5}', "'data' is not an array"),
    (b'{"info": [1 2], "data": [', "the header value 'info' is malformed"),
    (b'{"info" 1}', "the top-level key 'info' is not followed by ':'"),
    (b'{"in\\qfo": 1}', "malformed key at the top level"),
    (b'{"data": []] ', "unexpected character ']' at the top level"),
    (b'{"info": ' + b"[" * 100000, "the header value 'info' is malformed (nested too deeply)"),
    (b'{"info": ' + b"7" * 5000 + b', "data": [', "the header value 'info' is malformed (Exceeds"),
])
def test_broken_structure_stops_with_a_problem(raw, problem):
    t = tail()
    assert t.feed(raw) == []
    assert t.broken and not t.terminated
    assert any(problem in p for p in t.problems), t.problems
    assert t.feed(b"more") == []  # stays stopped


def test_deeply_nested_frame_is_malformed_not_a_crash():
    raw = incremental([_frame(0), "[" * 50000 + "\n}", _frame(1)])
    t = tail()
    out = t.feed(raw)
    assert [f["idx"] for f in out] == [0, 1]
    assert any("nested too deeply" in p for p in t.problems)


def test_integer_with_too_many_digits_is_a_malformed_frame():
    raw = incremental([_frame(0), '{\n    "idx": ' + "1" * 5000 + '\n}', _frame(1)])
    t = tail()
    assert [f["idx"] for f in t.feed(raw)] == [0, 1]
    assert any("Exceeds the limit" in p for p in t.problems)


def test_missing_data_array_is_reported():
    t = tail()
    assert t.feed(b'{"info": {}, "text": {}}') == []
    assert t.terminated and t.problems == ["data.json has no 'data' array"]


def test_invalid_utf8_is_replaced_and_reported_once():
    raw = incremental([_frame(0)]).replace(b"d", b"\xff", 1)
    t = tail()
    assert len(t.feed(raw[:100])) == 0
    assert len(t.feed(raw[100:])) == 1
    assert t.problems == ["data.json holds invalid UTF-8 bytes (replaced by U+FFFD)"]


def test_multibyte_characters_split_across_feeds():
    raw = incremental([_frame(0)])
    start = raw.index(GOAL.encode())
    t, out = feed_in_pieces(raw, list(range(start, start + len(GOAL.encode()) + 1)))
    assert t.header["text"]["goal"] == GOAL and len(out) == 1 and t.problems == []


def test_trailing_whitespace_keeps_the_frame_indent():
    raw = at_once([_frame(0), _frame(1)])
    first = raw.index(b"[\n") + 2
    t, out = feed_in_pieces(raw, [first, first + 3, first + 8])  # split inside the indent
    assert len(out) == 2 and t._state.frame_indent == 8


@pytest.mark.parametrize(("text", "short"), [
    ('{"a": 1,   ', True), ('{"a": 1.', True), ('{"a": 1e+', True), ('{"a": Na', True),
    ('{"a": -Infin', True), ('{"a": "abc', True), ('{"a": tr', True), ('{"a"', True),
    ('{"a": x}', False), ('{"a": 1 2, "b": 3, "c": 4}', False), ('{"a": "x\ny"}', False),
    ('{"a": nul}', False),
])
def test_cut_short_tells_incomplete_from_malformed(text, short):
    with pytest.raises(json.JSONDecodeError) as e:
        json.JSONDecoder().raw_decode(text)
    assert _cut_short(text, e.value) is short


@pytest.mark.parametrize(("data", "n"), [
    (b"", 0), (b"abc", 3), ("é".encode(), 2), ("é".encode()[:1], 0),
    (b"a" + "☕".encode()[:2], 1), (b"a" + "☕".encode(), 4),
    (b"a" + "🤖".encode()[:3], 1), (b"\x80\x80\x80\x80", 4), (b"a\xff", 2),
])
def test_complete_utf8_prefix(data, n):
    assert _complete_utf8(data) == n

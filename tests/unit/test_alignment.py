"""The vectorized forward recursion of ``align_causal`` against its formula, written out
one cell at a time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dqaf_tui.analysis.alignment import AlignParams, align_causal


def _by_the_formula(cost: np.ndarray, p: AlignParams, mobility: np.ndarray) -> list[int]:
    """``align_causal``'s docstring recursion, cell by cell, without normalization."""
    n_q, m = cost.shape
    inf = math.inf
    fwd = [0.0] + [inf] * (m - 1)
    bwd = [inf] * m
    out = []
    for n in range(n_q):
        mu = min(max(float(mobility[n]), 0.0), 1.0)

        def a(d: int, mu: float = mu) -> float:
            if d == 0:
                return p.pause_cost * mu
            return p.still_cost * (1.0 - mu) + p.skip_cost * (d - 1)

        jump = min(fwd) + p.jump_cost
        new_f, new_b = [], []
        for j in range(m):
            best_f = jump
            for d in range(p.max_advance + 1):
                if j - d >= 0:
                    best_f = min(best_f, fwd[j - d] + a(d), bwd[j - d] + p.switch_cost + a(d))
            best_b = bwd[j] + a(0)
            for d in range(1, p.max_retreat + 1):
                if j + d < m:
                    best_b = min(best_b, bwd[j + d] + p.retreat_cost * d,
                                 fwd[j + d] + p.switch_cost + p.retreat_cost * d)
            new_f.append(cost[n, j] + best_f)
            new_b.append(cost[n, j] + best_b)
        both = [min(f, b) for f, b in zip(new_f, new_b, strict=True)]
        out.append(int(np.argmin(both)))
        fwd, bwd = new_f, new_b
    return out


@pytest.mark.parametrize("seed", range(12))
def test_vectorized_recursion_equals_the_formula(seed):
    rng = np.random.default_rng(seed)
    n_q, m = int(rng.integers(1, 30)), int(rng.integers(1, 25))
    # a path the recursion should follow, with noise: forward, a regression, a stall
    path = np.clip(np.r_[np.linspace(0, m - 1, n_q // 2), np.linspace(m - 1, m // 3, n_q
                                                                       - n_q // 2)], 0, m - 1)
    cost = np.abs(np.arange(m)[None, :] - path[:, None]) * 0.3 + rng.random((n_q, m)) * 0.5
    mobility = rng.random(n_q)
    params = AlignParams(max_retreat=int(rng.integers(1, 5)), jump_cost=float(rng.choice([3, 40])))
    got = align_causal(cost, params, mobility)
    assert got.tolist() == _by_the_formula(cost, params, mobility)


def test_several_references_in_one_pass_equal_one_at_a_time():
    rng = np.random.default_rng(7)
    costs = [rng.random((20, m)) for m in (9, 15, 12)]
    stack = np.full((3, 20, 15), np.inf)
    for k, c in enumerate(costs):
        stack[k, :, :c.shape[1]] = c
    together = align_causal(stack)
    for k, c in enumerate(costs):
        assert together[k].tolist() == align_causal(c).tolist()


def test_follows_a_time_warped_copy_and_a_regression():
    ref = np.linspace(0.0, 1.0, 30)
    query = np.r_[ref[:10], np.repeat(ref[10:20], 2), ref[19:12:-1], ref[13:]]
    cost = np.abs(query[:, None] - ref[None, :]) * 20.0
    j = align_causal(cost)
    assert abs(j[9] - 9) <= 1                 # in step before the slow stretch
    assert abs(j[29] - 19) <= 1               # the slow stretch absorbed
    assert j[36] < j[30] - 3                  # the regression is followed backwards
    assert abs(j[-1] - 29) <= 1               # and the end is reached


def test_long_queries_equal_the_formula_too():
    """Past the renormalization of the running costs (every 64 rows)."""
    rng = np.random.default_rng(3)
    cost = rng.random((300, 20)) * 2.0
    mobility = rng.random(300)
    assert align_causal(cost, None, mobility).tolist() == \
        _by_the_formula(cost, AlignParams(), mobility)

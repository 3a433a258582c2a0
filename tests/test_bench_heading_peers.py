"""The scoring helpers of bench/bench_heading_peers.py (bench/_heading_eval.py): coverage, leave-one-out, headings."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import _heading_eval as he  # noqa: E402


def _quat_about_z(angle_rad: np.ndarray) -> np.ndarray:
    """w-first quaternions of a turn by ``angle_rad`` about ENU up (counter-clockwise seen from above)."""
    return np.column_stack([np.cos(angle_rad / 2), np.zeros_like(angle_rad), np.zeros_like(angle_rad),
                            np.sin(angle_rad / 2)])


def test_axis_heading_of_a_flat_phone_is_clockwise_from_north():
    # a turn of −90° about up (clockwise seen from above) points device +y east: heading +90°
    q = _quat_about_z(np.radians([0.0, -90.0, -180.0, 90.0]))
    h = np.degrees(he.axis_heading_rad(q, (0.0, 1.0, 0.0)))
    np.testing.assert_allclose(h, [0.0, 90.0, 180.0, 270.0], atol=1e-9)  # unwrapped: 270, not −90
    # lying flat, the walking direction of a phone held in front is device +y
    np.testing.assert_allclose(he.axis_heading_rad(q), np.radians(h), atol=1e-9)


def test_rotation_rows_are_proper_rotations():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = he.rotation_rows(q)
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", r, r), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)


def test_hold_at_never_looks_ahead():
    src_t = np.array([0.0, 1.0, 2.0])
    v = np.array([[10.0], [20.0], [30.0]])
    np.testing.assert_array_equal(he.hold_at(np.array([-1.0, 0.0, 0.99, 1.0, 5.0]), src_t, v)[:, 0],
                                  [10.0, 10.0, 10.0, 20.0, 30.0])


def test_coverage_counts_within_one_sigma_where_both_are_finite():
    c, n = he.coverage(np.array([1.0, -2.0, 2.5, np.nan, 0.0]), np.array([1.0, 2.0, 2.0, 1.0, np.nan]))
    assert (c, n) == (pytest.approx(2 / 3), 3)
    assert np.isnan(he.coverage(np.array([np.nan]), np.array([1.0]))[0])


def test_coverage_scale_reaches_the_target():
    rng = np.random.default_rng(0)
    e = rng.normal(scale=3.0, size=20000)
    s = np.full(e.size, 1.5)
    k = he.coverage_scale(e, s)
    assert k == pytest.approx(2.0, rel=0.03)  # a Gaussian's 68 % is 1 σ = 3 = 2 × 1.5
    assert he.coverage(e, k * s)[0] == pytest.approx(0.6827, abs=1e-3)


def test_held_out_coverage_never_uses_the_unit_itself():
    units = {"a": (np.array([1.0, 1.0]), np.ones(2)), "b": (np.array([4.0, 4.0]), np.ones(2)),
             "c": (np.array([4.0, 4.0]), np.ones(2))}
    out = he.held_out_coverage(units, target=0.5)
    assert out["a"][0] == pytest.approx(4.0) and out["a"][1] == 1.0  # k from b and c only
    assert out["b"][0] == pytest.approx(2.5) and out["b"][1] == 0.0


def test_leave_one_out_chooses_on_the_other_units():
    scores = {"x": {"u": 0.0, "v": 9.0, "w": 9.0}, "y": {"u": 5.0, "v": 1.0, "w": 1.0}}
    # x is best on u alone: u's own score never counts, so u gets y
    assert he.leave_one_out(scores) == {"u": "y", "v": "y", "w": "y"}


def test_ratio_is_against_the_lowest_finite_peer():
    assert he.ratio(2.0, {"a": 4.0, "b": 1.0, "c": float("nan")}) == (2.0, "b")
    r, k = he.ratio(2.0, {"a": float("nan")})
    assert np.isnan(r) and k == ""


def test_paired_p75_difference_tells_a_real_gap_from_noise():
    rng = np.random.default_rng(5)
    walks = [rng.gamma(2.0, 1.5, size=40) * rng.uniform(0.5, 2.0) for _ in range(20)]  # walks differ in scale
    # b is a's errors plus 1 m at every point: the interval is about +1 and excludes 0 (a) - (b) = −1
    d, lo, hi = he.paired_p75_difference(walks, [w + 1.0 for w in walks], n_boot=500)
    assert d == pytest.approx(-1.0, abs=1e-9)
    assert lo <= d <= hi < 0.0
    # b is a with independent noise of the same size: the interval holds 0
    other = [w * rng.uniform(0.8, 1.25, size=w.size) for w in walks]
    d, lo, hi = he.paired_p75_difference(walks, other, n_boot=500)
    assert lo < 0.0 < hi
    with pytest.raises(ValueError, match="same walks"):
        he.paired_p75_difference(walks, walks[:-1])


def test_block_means_keep_the_turn_and_the_clock():
    t = np.arange(10) * 0.01
    w = np.column_stack([np.linspace(0.0, 1.0, 10), np.ones(10), -np.arange(10.0)])
    tb, wb = he.block_means(t, 3), he.block_means(w, 3)
    assert tb.shape == (3,) and wb.shape == (3, 3)  # the partial last block (one sample) dropped
    np.testing.assert_allclose(tb, [0.01, 0.04, 0.07])  # each block's centre
    # the turn a block integrates (rate × its 3 samples' span) is kept
    np.testing.assert_allclose(wb.sum(axis=0) * 3, w[:9].sum(axis=0))
    assert he.block_means(t, 1).tolist() == t.tolist()

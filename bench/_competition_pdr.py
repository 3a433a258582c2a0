"""The peer process of ``bench/bench_evaluate_peer.py``: the Indoor Location Competition 2.0's own PDR.

For each walk given: the competition's ``io_f.read_data_file``, then its ``compute_f`` chain as its
``main.py`` runs it (``compute_steps(acce)``, ``compute_headings(ahrs)``, ``compute_stride_length``,
``compute_step_heading``, ``compute_rel_positions``); positions = the first waypoint + the cumulative
sum of the relative positions (its ``correct_positions``, which warps the track onto the waypoints,
is not used). The track is scored against the walk's own ``TYPE_WAYPOINT`` lines by the DESIGN.md
evaluation protocol, the way ``pdr evaluate`` scores a track (:meth:`pdr.position.track.TrackResult.position_at`,
re-done here in numpy so that this process imports nothing of pdr): the start (first waypoint) is
not scored; the estimate at each later waypoint time is the track interpolated linearly in time,
each step running from ``t_i - min(t_i - t_{i-1}, 1 s)`` to ``t_i`` (held still before it); error =
horizontal distance. Prints a row per walk and the pooled mean / median / P75 / P95, and the pooled
mean / P75 under plain point-to-point interpolation as well (``linear`` row).

The competition's code is imported by path from ``../shared/peers/indoor-location-competition-20``
beside the checkout (or ``--peer DIR``); it needs numpy and scipy only. It is never a dependency of pdr.

    python bench/_competition_pdr.py [--peer DIR] WALK.txt [WALK.txt ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT.parent / "shared" / "peers" / "indoor-location-competition-20"
MAX_STEP_S = 1.0  # as pdr.position.track.MAX_STEP_DURATION_S: a longer gap between steps is a pause


def load_peer(peer: Path = PEER):  # noqa: ANN201
    """The competition's (io_f, compute_f) modules, imported from ``peer``."""
    if not (peer / "io_f.py").is_file() or not (peer / "compute_f.py").is_file():
        raise FileNotFoundError(f"expected io_f.py and compute_f.py in {peer}")
    sys.path.insert(0, str(peer))
    import compute_f
    import io_f

    return io_f, compute_f


def peer_track(path, io_f, compute_f):  # noqa: ANN001, ANN201
    """(step_t_ms, xy (M, 2), waypoints (K, 3) [t_ms, x, y]) of one walk, by the competition's chain."""
    data = io_f.read_data_file(str(path))
    step_t, _step_i, step_max_min = compute_f.compute_steps(data.acce)
    headings = compute_f.compute_headings(data.ahrs)
    lengths = compute_f.compute_stride_length(step_max_min)
    step_headings = compute_f.compute_step_heading(step_t, headings)
    rel = compute_f.compute_rel_positions(lengths, step_headings)
    wp = np.asarray(data.waypoint, dtype=np.float64)
    xy = wp[0, 1:3] + np.cumsum(rel[:, 1:3], axis=0)
    return np.asarray(rel[:, 0], dtype=np.float64), xy, wp


def score(step_t_ms, xy, wp, timed: bool = True) -> np.ndarray:  # noqa: ANN001
    """Errors (m) at the waypoints after the first; ``timed``: each step lasts at most 1 s (pdr's model)."""
    t = np.r_[wp[0, 0], step_t_ms] / 1000.0
    p = np.vstack([wp[0, 1:3], xy])
    if timed and t.size >= 2:
        begin = t[1:] - np.minimum(np.diff(t), MAX_STEP_S)
        pause = begin > t[:-1]
        t = np.concatenate([t, begin[pause]])
        p = np.concatenate([p, p[:-1][pause]])
        order = np.argsort(t, kind="stable")
        t, p = t[order], p[order]
    q = wp[1:, 0] / 1000.0
    est = np.column_stack([np.interp(q, t, p[:, 0]), np.interp(q, t, p[:, 1])])
    return np.hypot(*(est - wp[1:, 1:3]).T)


def _stats(e: np.ndarray) -> str:
    if e.size == 0:
        return f"{0:4d} {'-':>6} {'-':>6} {'-':>6} {'-':>6}"
    return (
        f"{e.size:4d} {e.mean():6.2f} {np.median(e):6.2f} {np.percentile(e, 75):6.2f} "
        f"{np.percentile(e, 95):6.2f}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("walks", nargs="+", type=Path)
    ap.add_argument("--peer", type=Path, default=PEER, help="folder holding io_f.py and compute_f.py")
    a = ap.parse_args(argv)
    try:
        io_f, compute_f = load_peer(a.peer)
    except FileNotFoundError as ex:
        print(f"_competition_pdr: {ex}", file=sys.stderr)
        return 2
    print(f"{'walk':<28} {'pts':>4} {'mean':>6} {'med':>6} {'P75':>6} {'P95':>6} {'steps':>6}")
    errs, lin, failed = [], [], []
    for f in a.walks:
        try:
            st, xy, wp = peer_track(f, io_f, compute_f)
            e = score(st, xy, wp)
        except Exception as ex:  # noqa: BLE001  (the peer's own failure on a walk: reported, not hidden)
            failed.append(f.name)
            print(f"{f.name[-28:]:<28} FAILED {type(ex).__name__}: {ex}")
            continue
        errs.append(e)
        lin.append(score(st, xy, wp, timed=False))
        print(f"{f.name[-28:]:<28} {_stats(e)} {st.size:6d}")
    print("-" * 66)
    e_all = np.concatenate(errs) if errs else np.zeros(0)
    l_all = np.concatenate(lin) if lin else np.zeros(0)
    print(f"{f'pooled ({len(errs)} walks)':<28} {_stats(e_all)}")
    print(f"{'linear (point to point)':<28} {_stats(l_all)}")
    if failed:
        print(f"failed on {len(failed)} walk(s): {' '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

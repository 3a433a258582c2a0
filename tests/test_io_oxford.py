"""Oxford Step Counter reader: real files (repairs, step truth) and synthetic edge cases."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.io import detect_format, read_trace
from pdr.io.oxford import read_oxford
from pdr.trace import ACC


def test_real_files(shared_data):
    files = sorted((shared_data / "oxford-step-counter" / "validation").glob("*.csv"))
    if not files:
        pytest.skip("no Oxford files")
    assert len(files) == 12
    for f in files:
        assert detect_format(f) == "oxford"
        tr = read_trace(f)
        s = tr[ACC]
        assert np.all(np.diff(s.t_s) > 0)
        assert s.rate_hz == pytest.approx(100.0, rel=0.1)
        gt = tr.metadata.extra["gt_steps"]
        assert 326 <= gt <= 361 and len(tr.truth.events["step_t_s"]) == gt
        assert tr.metadata.extra["carry"] in f.name and tr.metadata.extra["user"] in f.name
    hand = read_oxford(next(f for f in files if "user1_hand" in f.name))
    assert any("all accelerations exactly 0" in w for w in hand.warnings)
    assert not (hand[ACC].values == 0).all(axis=1).any()
    neck = read_oxford(next(f for f in files if "user1_neckpouch" in f.name))
    assert any("dropped 2 samples with a duplicate timestamp" in w for w in neck.warnings)
    assert hand.metadata.start_utc.isoformat() == "2017-09-26T10:33:09.895000+00:00"


def test_synthetic(tmp_path):
    t = 1_000_000_000 + np.arange(300) * 10_000_000
    gt = np.cumsum(np.arange(300) % 50 == 49)
    gt[200:] += 2  # a jump by 2 counts twice
    rows = ["0,0.0,0.0,0.0,0,0,0".replace("0,", f"{t[0] - 10_000_000},", 1)]
    rows += [f"{t[i]},0.1,0.2,9.8,{gt[i]},{gt[i]},0" for i in range(300)]
    rows.insert(50, rows[50])  # duplicate timestamp
    p = tmp_path / "user9_hand_1506421989895.csv"
    p.write_text("\n".join(rows) + "\n")
    tr = read_oxford(p)
    assert len(tr[ACC]) == 300
    assert tr.metadata.extra["gt_steps"] == int(gt[-1])
    st = tr.truth.events["step_t_s"]
    assert len(st) == int(gt[-1])
    assert np.sum(st == t[200] / 1e9) == 2
    w = " | ".join(tr.warnings)
    assert "all accelerations exactly 0" in w and "duplicate timestamp" in w


def test_errors(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("1,2,3\n")
    with pytest.raises(TraceError, match=r"x.csv:1: expected 7 comma-separated fields"):
        read_oxford(p)
    p.write_text("")
    with pytest.raises(TraceError, match="empty file"):
        read_oxford(p)


@pytest.mark.parametrize("bad", ["-1e308", "1e12", "nan", "inf", "123456789"])
def test_a_corrupt_step_count_is_ignored_not_a_crash(tmp_path, bad):
    # found by bench/fuzz_cli.py: one steps_gt value of -1e308 made np.repeat raise, 1e12 asked for 7 TiB
    t = 1_000_000_000 + np.arange(300) * 10_000_000
    gt = np.cumsum(np.arange(300) % 50 == 49).astype(object)
    gt[120] = bad
    rows = [f"{t[i]},0.1,0.2,9.8,{gt[i]},{gt[i]},0" for i in range(300)]
    p = tmp_path / "user9_hand_1506421989895.csv"
    p.write_text("\n".join(rows) + "\n")
    tr = read_oxford(p)
    steps = tr.truth.events["step_t_s"]
    assert len(steps) == 6 and tr.metadata.extra["gt_steps"] == 6  # a step every 50 samples
    assert any("steps_gt" in w or "NaN/inf" in w for w in tr.warnings)

"""Device profiles: a phone's hard iron kept across recordings (``--device-profile``)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from pdr.calibration.online import DeviceProfile, HardIronRefiner
from pdr.cli import main
from pdr.errors import ConfigError
from pdr.io import read_trace
from pdr.resources import traces_dir

RAW = traces_dir() / "office_hand_raw.pdr.zip"


def test_profile_round_trip_and_refusals(tmp_path):
    p = tmp_path / "phone.json"
    assert DeviceProfile.load(p) == DeviceProfile()  # a missing file is a new profile
    assert DeviceProfile().calibration() is None
    prof = DeviceProfile(device="OPPO R9", hard_iron_ut=(1.0, -2.0, 3.0), recordings=2)
    prof.save(p)
    back = DeviceProfile.load(p)
    assert back.hard_iron_ut == (1.0, -2.0, 3.0) and back.device == "OPPO R9" and back.recordings == 2
    assert np.array_equal(back.calibration().hard_iron_ut, [1.0, -2.0, 3.0])
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="bad.json: device profile: expected JSON"):
        DeviceProfile.load(tmp_path / "bad.json")
    (tmp_path / "other.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(ConfigError, match="expected 'format': 'pdr-device-profile'"):
        DeviceProfile.load(tmp_path / "other.json")
    d = prof.to_dict()
    d["hard_iron_ut"] = [1e9, 0, 0]
    (tmp_path / "big.json").write_text(json.dumps(d))
    with pytest.raises(ConfigError, match="hard_iron_ut: expected 3 finite numbers within"):
        DeviceProfile.load(tmp_path / "big.json")
    with pytest.raises(ConfigError, match="regular file"):
        DeviceProfile.load(tmp_path)


def test_track_creates_then_updates_a_profile(tmp_path, capsys):
    p = tmp_path / "phone.json"
    true_h = np.asarray(read_trace(RAW).metadata.extra["hard_iron_ut"])
    assert main(["track", str(RAW), "--device-profile", str(p), "--out", str(tmp_path / "t.json")]) == 0
    first = DeviceProfile.load(p)
    assert first.recordings == 1 and np.abs(np.asarray(first.hard_iron_ut) - true_h).max() < 6.0
    assert "hard iron" in capsys.readouterr().err
    assert main(["track", str(RAW), "--device-profile", str(p), "--out", str(tmp_path / "t.json")]) == 0
    second = DeviceProfile.load(p)
    assert second.recordings == 2 and np.abs(np.asarray(second.hard_iron_ut) - true_h).max() < 6.0
    (tmp_path / "bad.json").write_text("[]")
    assert main(["track", str(RAW), "--device-profile", str(tmp_path / "bad.json")]) == 2
    assert "device profile" in capsys.readouterr().err


def test_stream_refines_and_writes_the_profile(tmp_path, monkeypatch, capsys):
    tr = read_trace(RAW)
    rows = []
    for kind, name in (("acc", "accelerometer"), ("gyro", "gyroscope"), ("mag_uncal", "magnetometer_uncalibrated")):
        s = tr[name]
        rows += [(float(t), kind, v) for t, v in zip(s.t_s, s.values[:, :3], strict=True)]
    rows.sort(key=lambda r: r[0])
    text = "\n".join(json.dumps({"t_s": t, "type": k, "x": float(v[0]), "y": float(v[1]), "z": float(v[2])})
                     for t, k, v in rows)
    p = tmp_path / "phone.json"
    monkeypatch.setattr("sys.stdin", io.StringIO(text + "\n"))
    assert main(["stream", "--device-profile", str(p)]) == 0
    out = capsys.readouterr()
    assert len(out.out.splitlines()) > 1000
    prof = DeviceProfile.load(p)
    assert prof.recordings == 1
    assert np.abs(np.asarray(prof.hard_iron_ut) - np.asarray(tr.metadata.extra["hard_iron_ut"])).max() < 6.0


def test_refiner_with_a_prior_and_no_turning_keeps_the_prior():
    r = HardIronRefiner(prior_hard_iron_ut=(5.0, 6.0, 7.0))
    for i in range(500):  # lying still: nothing to learn
        r.update(i * 0.02, (20.0, 0.0, -40.0), (0.0, 0.0, 0.0))
    assert r.accepted == 0 and np.array_equal(r.hard_iron_ut, [5.0, 6.0, 7.0])
    assert DeviceProfile(hard_iron_ut=(5.0, 6.0, 7.0)).updated(r).hard_iron_ut == (5.0, 6.0, 7.0)

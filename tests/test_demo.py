"""``pdr demo`` and ``pdr simulate`` from the command line; the shipped sample walks."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from pdr.cli import main
from pdr.resources import maps_dir, traces_dir

ROOT = Path(__file__).resolve().parents[1]


def test_demo_runs_the_default_walk_and_writes_the_figure(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["demo"]) == 0
    out, err = capsys.readouterr()
    assert (
        "hall_hand.pdr.zip" in out
        and "turn-in-place calibration" in out
        and "OS-calibrated magnetometer" in out
    )
    assert list(tmp_path.iterdir()) == []  # nothing left in the current folder
    fig = Path(err.split("wrote ")[-1].strip())  # a new folder of the temporary folder, its path printed
    assert fig.name == "pdr_demo.png" and fig.parent.name.startswith("pdr-demo-")
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (fig.parent.stat().st_mode & 0o077) == 0  # made for this run, the user's alone
    shutil.rmtree(fig.parent)


def test_demo_json_metrics(tmp_path, capsys):
    assert main(["demo", "--json", "--out", str(tmp_path / "d.svg")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in d["traces"]] == ["turn-in-place calibration", "OS-calibrated magnetometer"]
    for r in d["traces"]:
        assert r["n"] > 1000 and 0 < r["mean_m"] < 10.0  # the pipeline tracks the sample walk
        assert abs(r["step_count_error_pct"]) < 10
    assert "true h" in d["calibration"]
    assert (tmp_path / "d.svg").stat().st_size > 1000


def test_demo_on_another_walk_and_bad_input(tmp_path, capsys):
    walk = traces_dir() / "office_pocket.pdr.zip"
    assert main(["demo", "--trace", str(walk), "--out", str(tmp_path / "p.png")]) == 0
    assert "no turn in place" in capsys.readouterr().out
    assert main(["demo", "--turn", "5", "--out", str(tmp_path / "x.png")]) == 2
    assert "--turn: expected two numbers" in capsys.readouterr().err
    assert main(["demo", "--trace", str(tmp_path / "missing.pdr.zip")]) == 2
    assert main(["demo", "--out", str(tmp_path / "fig.bmp")]) == 2
    assert "expected a figure file ending in .png" in capsys.readouterr().err
    assert main(["demo", "--list"]) == 0
    assert len(capsys.readouterr().out.split()) == 4


def test_sample_walks_are_small_complete_and_on_their_maps():
    from pdr.floorplan import load_floorplan
    from pdr.io import read_trace

    walks = sorted(traces_dir().glob("*.pdr.zip"))
    assert 3 <= len(walks) <= 4
    for p in walks:
        assert p.stat().st_size < 2_000_000
        tr = read_trace(p)
        fp = load_floorplan(maps_dir() / tr.metadata.extra["map_file"], level=tr.metadata.floor_name or None)
        xy = np.column_stack([tr.truth.x_m, tr.truth.y_m])
        assert not fp.crossings(xy).any()
        assert {"heading_true_deg", "walk_heading_true_deg", "qw"} <= set(tr.truth.series)
        assert tr.truth.events["step_t_s"].size > 100


def test_make_traces_regenerates_the_shipped_walks(tmp_path):
    script = ROOT / "scripts" / "make_traces.py"
    if not script.exists():
        pytest.skip("scripts/ is not part of an installed package")
    spec = importlib.util.spec_from_file_location("make_traces", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    recorded = json.loads((ROOT / "traces" / mod.VERSIONS_FILE).read_text())
    if recorded != mod.generator_versions():
        pytest.skip(f"sample walks were made with {recorded}, this is {mod.generator_versions()}")
    bad = [d for p in mod.make(tmp_path) for d in mod.walk_differences(p, ROOT / "traces" / p.name)]
    assert not bad, bad


def test_simulate_command_writes_what_the_library_makes(tmp_path, capsys):
    from pdr.floorplan import load_floorplan
    from pdr.io import read_trace
    from pdr.simulate import SimConfig, simulate_walk

    out = tmp_path / "w.pdr.zip"
    m = str(maps_dir() / "office.geojson")
    args = ["simulate", "--map", m, "--out", str(out), "--seed", "7", "--duration-s", "30", "--rate-hz", "50",
            "--carry", "pocket", "--hard-iron", "10,20,-30", "--anomalies", "2", "--turn-in-place", "1"]  # fmt: skip
    assert main(args) == 0
    assert "steps" in capsys.readouterr().err
    back = read_trace(out)
    cfg = SimConfig(seed=7, duration_s=30, rate_hz=50, carry="pocket", hard_iron_ut=(10, 20, -30), anomalies=2,
                    turn_in_place=1)  # fmt: skip
    ref = simulate_walk(load_floorplan(m), cfg)
    np.testing.assert_array_equal(back["accelerometer"].values, ref["accelerometer"].values)
    np.testing.assert_array_equal(back.truth.x_m, ref.truth.x_m)
    assert back.metadata.extra["hard_iron_ut"] == [10.0, 20.0, -30.0]
    out2 = tmp_path / "w2.pdr.zip"
    assert main(args[:4] + [str(out2)] + args[5:]) == 0
    assert out.read_bytes() == out2.read_bytes()  # same seed, same bytes


def test_simulate_command_route_and_noise_free(tmp_path):
    from pdr.io import read_trace

    out = tmp_path / "r.pdr.zip"
    assert (
        main(["simulate", "--route", "0,0;15,0;15,8", "--out", str(out), "--noise-free", "--rate-hz", "25"])
        == 0
    )
    tr = read_trace(out)
    assert tr.truth.x_m.max() == pytest.approx(15.0, abs=0.3)
    assert tr.metadata.extra["hard_iron_ut"] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--carry", "head"], "--carry: expected one of hand, pocket, swing"),
        (["--rate-hz", "10"], "--rate-hz: expected a rate between 25 and 200"),
        (["--route", "1,2;x"], "--route: point 2: expected x,y"),
        (["--route", "1,1;50,1"], "outside the walkable area"),
        (["--hard-iron", "1,2"], "--hard-iron: expected 3 comma-separated numbers"),
        (["--soft-iron", "1,0,0"], "--soft-iron: expected 9"),
        (["--turn-in-place", "7"], "--turn-in-place"),
        (["--duration-s", "1"], "--duration-s"),
        (["--lat-deg", "10"], "--lat-deg/--lon-deg"),
    ],
)
def test_simulate_command_bad_values_exit_2(tmp_path, capsys, extra, message):
    out = str(tmp_path / "x.pdr.zip")
    assert main(["simulate", "--map", str(maps_dir() / "office.geojson"), "--out", out] + extra) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_simulate_command_needs_a_map_or_route_and_the_own_format(tmp_path, capsys):
    assert main(["simulate", "--out", str(tmp_path / "x.pdr.zip")]) == 2
    assert "expected --map MAP" in capsys.readouterr().err
    assert main(["simulate", "--route", "0,0;5,0", "--out", str(tmp_path / "x.csv")]) == 2
    assert "ending in .pdr.zip" in capsys.readouterr().err


def test_demo_finds_a_microsoft_walks_map_like_track(shared_data, tmp_path, capsys):
    f = sorted((shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))[0]
    assert main(["demo", "--trace", str(f), "--out", str(tmp_path / "d.png"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["map"].endswith("geojson_map.json")
    assert out["traces"][0]["wall_crossings"] >= 0  # scored on the plan

"""No output of any command is written through a symbolic link or onto an input (issue 21, item 3).

The unit tests pin :mod:`pdr.safe_files` (a new file of an unpredictable name renamed over the
target; a link refused at check time and at write time; the mode kept; nothing left behind);
the command tests put a symbolic link, or a hard link to an input, at each command's output path
and check the one-line refusal, exit 2, and that the file the link points to is untouched.
"""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path

import pytest

from pdr.cli import main
from pdr.errors import PdrInputError
from pdr.resources import maps_dir, traces_dir
from pdr.safe_files import OutputRefused, check_output, output_path, write_bytes, write_text

HALL = traces_dir() / "hall_hand.pdr.zip"
PLAN = maps_dir() / "hall.geojson"


@pytest.fixture
def victim(tmp_path):
    """A file that is no input of anything: what a planted link points to."""
    p = tmp_path / "victim.txt"
    p.write_text("precious\n")
    return p


def _one_error(capsys, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    for w in words:
        assert str(w) in err[0], (w, err[0])
    return err[0]


# ----------------------------------------------------------------------------- the module


def test_write_replaces_the_file_by_a_rename_and_leaves_nothing_else(tmp_path):
    p = tmp_path / "out.json"
    p.write_text("old")
    os.chmod(p, 0o640)
    ino = os.stat(p).st_ino
    write_text(p, "new")
    assert p.read_text() == "new" and os.stat(p).st_ino != ino  # a new file, renamed over the old one
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o640  # the old file's permission bits
    assert sorted(os.listdir(tmp_path)) == ["out.json"]
    q = tmp_path / "fresh.json"
    write_bytes(q, b"x")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(os.stat(q).st_mode) == 0o666 & ~umask  # as open() would make it


def test_a_symlink_at_the_output_is_refused_never_followed(tmp_path, victim):
    link = tmp_path / "out.html"
    link.symlink_to(victim)
    for write in (lambda: write_text(link, "x"), lambda: write_bytes(link, b"x"),
                  lambda: output_path(link).__enter__()):
        with pytest.raises(OutputRefused, match=r"out\.html: an existing symbolic link; refusing to write through it"):
            write()
    assert victim.read_text() == "precious\n" and link.is_symlink()
    dangling = tmp_path / "dangling.png"
    dangling.symlink_to(tmp_path / "nowhere" / "x")
    with pytest.raises(OutputRefused, match="symbolic link"):
        write_text(dangling, "x")
    assert not (tmp_path / "nowhere").exists()
    assert issubclass(OutputRefused, PdrInputError)


def test_a_link_planted_while_the_writer_works_is_replaced_not_written_through(tmp_path, victim):
    p = tmp_path / "fig.svg"
    with pytest.raises(OutputRefused, match="symbolic link"), output_path(p) as tmp:
        tmp.write_text("<svg/>")
        p.symlink_to(victim)  # someone is quick: the check after the writer sees it
    assert victim.read_text() == "precious\n"
    assert sorted(os.listdir(tmp_path)) == ["fig.svg", "victim.txt"]  # the private folder is gone


def test_a_failed_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "walk.pdr.zip"
    p.write_bytes(b"old")
    with pytest.raises(RuntimeError), output_path(p) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("disk gone")
    assert p.read_bytes() == b"old" and sorted(os.listdir(tmp_path)) == ["walk.pdr.zip"]


def test_an_input_under_another_name_is_refused(tmp_path):
    src = tmp_path / "walk.csv"
    src.write_text("t_s\n1\n")
    hard = tmp_path / "hard.json"
    os.link(src, hard)
    with pytest.raises(OutputRefused, match=r"hard\.json: refusing to write over the input .*walk\.csv"):
        write_text(hard, "x", inputs=[src])
    soft = tmp_path / "soft.json"
    soft.symlink_to(src)
    with pytest.raises(OutputRefused, match="refusing to write over the input"):
        check_output(soft, [src], "--out")
    folder = tmp_path / "export"
    folder.mkdir()
    with pytest.raises(OutputRefused, match="into the input folder"):
        check_output(folder / "x.json", [folder])
    assert src.read_text() == "t_s\n1\n"


def test_folders_fifos_and_devices(tmp_path):
    with pytest.raises(OutputRefused, match="expected a regular file to write, found a folder"):
        write_text(tmp_path, "x")
    fifo = tmp_path / "f.json"
    os.mkfifo(fifo)
    with pytest.raises(OutputRefused, match="found a FIFO"):
        write_text(fifo, "x")  # never opened: it would wait for a reader
    if os.path.exists("/dev/null"):
        write_text("/dev/null", "discarded")  # a device is written in place, never replaced
        assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_the_device_profile_no_longer_goes_through_a_fixed_tmp_name(tmp_path, victim):
    from pdr.calibration.online import DeviceProfile

    p = tmp_path / "phone.json"
    (tmp_path / "phone.json.tmp").symlink_to(victim)  # the old fixed temporary name
    DeviceProfile(device="x", hard_iron_ut=(1.0, 2.0, 3.0)).save(p)
    assert victim.read_text() == "precious\n" and not p.is_symlink()
    assert DeviceProfile.load(p).hard_iron_ut == (1.0, 2.0, 3.0)
    p.unlink()
    p.symlink_to(victim)
    with pytest.raises(OutputRefused, match="symbolic link"):
        DeviceProfile(device="x").save(p)
    assert victim.read_text() == "precious\n"


# ----------------------------------------------------------------------------- every command


@pytest.fixture
def walk(tmp_path):
    p = tmp_path / "walk.pdr.zip"
    shutil.copy(HALL, p)
    return p


def _linked(tmp_path, name, to):
    p = tmp_path / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.symlink_to(to)
    return p


def _hard(tmp_path, name, to):
    p = tmp_path / name
    p.parent.mkdir(parents=True, exist_ok=True)
    os.link(to, p)
    return p


@pytest.mark.parametrize("make", ["symlink", "input"])
@pytest.mark.parametrize("command", ["track", "calibrate", "demo", "replay", "profile", "simulate", "map",
                                     "evaluate", "study-figure", "study-report"])
def test_no_command_writes_through_a_link_or_onto_an_input(command, make, walk, tmp_path, victim, capsys):
    """Each command's output path is a symlink to a bystander file, or a hard link to one of its inputs."""
    plan = tmp_path / "plan.geojson"
    shutil.copy(PLAN, plan)
    out_name, inp = {
        "track": ("t.json", walk), "calibrate": ("cal.json", walk), "demo": ("demo.png", walk),
        "replay": ("page.html", walk), "profile": ("prof.json", walk), "simulate": ("sim.pdr.zip", plan),
        "map": ("plan.png", plan), "evaluate": ("figs/error_cdf.png", walk),
        "study-figure": ("rep/tracks.png", walk), "study-report": ("rep/report.html", walk),
    }[command]
    out = _linked(tmp_path, out_name, victim) if make == "symlink" else _hard(tmp_path, out_name, inp)
    before = inp.read_bytes()
    argv = {
        "track": ["track", walk, "--out", out], "calibrate": ["calibrate", walk, "--out", out],
        "demo": ["demo", "--trace", walk, "--out", out], "replay": ["replay", walk, "--out", out],
        "profile": ["profile", walk, "--out", out],
        "simulate": ["simulate", "--map", plan, "--out", out, "--duration-s", "20"],
        "map": ["map", plan, "--plot", out], "evaluate": ["evaluate", walk, "--plot", out.parent],
        "study-figure": ["study", walk, "--out", out.parent], "study-report": ["study", walk, "--out", out.parent],
    }[command]
    code = main([str(a) for a in argv])
    what = "an existing symbolic link; refusing to write through it" if make == "symlink" else \
        "refusing to write over the input"
    _one_error(capsys, out, what)
    assert code == 2
    assert victim.read_text() == "precious\n" and inp.read_bytes() == before
    assert (out.is_symlink() if make == "symlink" else os.path.samefile(out, inp))


def test_stream_device_profile_link_is_refused(tmp_path, victim, capsys, monkeypatch):
    import io

    from pdr.calibration.online import DeviceProfile

    real = tmp_path / "real.json"
    DeviceProfile(device="x", hard_iron_ut=(1.0, 2.0, 3.0)).save(real)
    link = _linked(tmp_path, "phone.json", real)
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    code = main(["stream", "--device-profile", str(link)])
    err = capsys.readouterr().err
    assert code == 2 and "symbolic link" in err and str(link) in err
    assert DeviceProfile.load(real).hard_iron_ut == (1.0, 2.0, 3.0) and link.is_symlink()


def test_simulate_and_map_write_through_the_safe_path(tmp_path, capsys):
    from pdr.io import read_trace

    out = tmp_path / "sim.pdr.zip"
    out.write_bytes(b"an old walk")
    assert main(["simulate", "--route", "0,0;8,0", "--out", str(out)]) == 0
    assert read_trace(out).truth is not None
    fig = tmp_path / "plan.svg"
    assert main(["map", str(PLAN), "--plot", str(fig)]) == 0
    assert fig.read_text().lstrip().startswith("<?xml")
    assert sorted(os.listdir(tmp_path)) == ["plan.svg", "sim.pdr.zip"]  # no temporary left
    capsys.readouterr()


def test_the_study_library_checks_every_file_before_writing_one(tmp_path, victim, monkeypatch):
    import pdr.study.report as sr
    from pdr.study.run import StudyConfig

    monkeypatch.setattr(sr, "_figures", lambda *a: {})
    out = tmp_path / "rep"
    out.mkdir()
    (out / "results.json").symlink_to(victim)
    cfg = StudyConfig(calibrations=("os",), headings=("compass",), declinations=(True,), map_matching=(False,))
    summary = sr.summarize(cfg, [], [])
    meta = {"command": "pdr study", "versions": {}, "config": cfg.to_dict(), "elapsed_s": 0.0, "runner": "x"}
    with pytest.raises(OutputRefused, match=r"results\.json: an existing symbolic link"):
        sr.write_report(out, cfg, [], summary, meta)
    assert sorted(p.name for p in out.iterdir()) == ["results.json"]  # report.md not written first
    assert victim.read_text() == "precious\n"
    (out / "results.json").unlink()
    inp = tmp_path / "walk.txt"
    inp.write_text("w")
    os.link(inp, out / "report.md")
    with pytest.raises(OutputRefused, match="refusing to write over the input"):
        sr.write_report(out, cfg, [], summary, meta, inputs=[inp])
    assert inp.read_text() == "w"
    Path(out / "report.md").unlink()
    files = sr.write_report(out, cfg, [], summary, meta, inputs=[inp])
    assert {f.name for f in files} == {"report.md", "report.html", "results.json"}

"""pdr replay: the page model, the HTML writer, the CLI, and the page itself in headless Chromium."""

from __future__ import annotations

import dataclasses
import json
import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _floorplan_helpers import box, feat, write_plan  # noqa: E402
from _track_helpers import synth_walk  # noqa: E402

from pdr.cli import main  # noqa: E402
from pdr.commands.replay import parse_compare  # noqa: E402
from pdr.errors import ConfigError  # noqa: E402
from pdr.resources import maps_dir  # noqa: E402
from pdr.view.replay import json_for_script, render_replay, replay_walk, simplify_timed, write_replay  # noqa: E402

MUSEUM = maps_dir() / "museum.imdf"


def page_data(path: Path) -> dict:
    """The JSON the page holds."""
    text = Path(path).read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="pdr-data">(.*?)</script>', text, re.S)
    assert m, "no data script in the page"
    return json.loads(m.group(1))


# --------------------------------------------------------------------------- model, writer (no browser)


def test_simplify_timed_keeps_every_walker_within_tol():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.005, 0.02, 5000))
    xy = np.cumsum(rng.normal(0, 0.02, (5000, 2)), axis=0)
    xy[2000:2600] = xy[2000]  # a pause
    keep = np.zeros(t.size, bool)
    keep[1234] = True
    for tol in (0.005, 0.05, 0.5):
        idx = simplify_timed(t, xy, tol, keep)
        assert idx[0] == 0 and idx[-1] == t.size - 1 and 1234 in idx
        assert np.all(np.diff(idx) > 0)
        back = np.column_stack([np.interp(t, t[idx], xy[idx, 0]), np.interp(t, t[idx], xy[idx, 1])])
        assert np.hypot(*(back - xy).T).max() <= tol + 1e-12
    assert len(simplify_timed(t, xy, 0.5)) < len(simplify_timed(t, xy, 0.005)) < t.size


def _dp_reference(t, xy, tol):
    """The textbook recursive time-aware Douglas-Peucker, one segment at a time."""
    keep = {0, len(t) - 1}

    def split(a, b):
        if b - a < 2:
            return
        w = (t[a + 1:b] - t[a]) / (t[b] - t[a])
        d = np.hypot(*(xy[a + 1:b] - xy[a] - w[:, None] * (xy[b] - xy[a])).T)
        k = int(np.argmax(d))
        if d[k] > tol:
            keep.add(a + 1 + k)
            split(a, a + 1 + k)
            split(a + 1 + k, b)

    split(0, len(t) - 1)
    return sorted(keep)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_simplify_timed_is_douglas_peucker(seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.01, 0.1, 500))
    xy = np.cumsum(rng.normal(0, 0.05, (500, 2)), axis=0)
    for tol in (0.01, 0.1):
        assert simplify_timed(t, xy, tol).tolist() == _dp_reference(t, xy, tol)


def test_json_for_script_cannot_close_the_script():
    s = json_for_script({"n": "</script><!-- & \u2028"})
    assert "<" not in s and ">" not in s and "&" not in s and "\u2028" not in s
    assert json.loads(s) == {"n": "</script><!-- & \u2028"}


@pytest.mark.parametrize("spec, changes", [
    ("heading=compass", {"heading_source": "compass"}),
    ("online-calibration=ellipsoid,match", {"calibration_method": "ellipsoid", "positioner": "map-match"}),
    ("declination=3.5, refine=off", {"declination": 3.5}),
    ("stride-model=kim,carry=pocket", {"stride_model": "kim", "carry": "pocket"}),
])
def test_parse_compare(spec, changes):
    assert parse_compare(spec).changes == changes
    assert parse_compare(spec).label == spec


def test_parse_compare_refine_is_a_heading_option():
    from pdr.pipeline.config import PipelineConfig

    spec = parse_compare("refine=off,heading=compass")
    assert spec.heading_changes == {"refine": None}
    c = spec.apply(PipelineConfig())
    assert c.heading.refine is None and not c.refine_calibration and c.heading_source == "compass"
    assert spec.apply(PipelineConfig()).positioner == "dead-reckoning"
    assert parse_compare("refine=on").apply(PipelineConfig().with_heading(refine=None)).refine_calibration


@pytest.mark.parametrize("spec, match", [
    ("colour=red", r"--compare colour=red: expected KEY=VALUE with KEY one of heading, .*found 'colour'"),
    ("heading=magic", r"expected heading= one of auto, .*found 'magic'"),
    ("heading", r"expected a value after heading="),
    ("heading=gyro,heading=compass", r"expected each key once, found 'heading' twice"),
    ("match=maybe", r"expected match, match=on or match=off"),
    ("", r"found an empty item"),
    ("declination=east", r"declination= auto, none or degrees, found 'east'"),
])
def test_parse_compare_refuses(spec, match):
    with pytest.raises(ConfigError, match=match):
        parse_compare(spec)


@pytest.fixture(scope="module")
def square(tmp_path_factory):
    """A square walk with truth, the same without truth, and a plan far from both."""
    d = tmp_path_factory.mktemp("replay")
    from pdr.io.native import write_trace

    tr = synth_walk(leg_s=8.0)
    write_trace(tr, d / "square.pdr.zip")
    write_trace(dataclasses.replace(tr, truth=None), d / "notruth.pdr.zip")
    write_plan(d / "far.geojson", [feat("room", "Polygon", box(500, 500, 510, 510), name="Far")])
    return d


def test_page_model_escapes_names_and_has_no_external_reference(square):
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, run_pipeline

    tr = read_trace(square / "square.pdr.zip")
    res = run_pipeline(tr, PipelineConfig())
    evil = 'a</script><script>alert(1)</script><!--"&'
    w = replay_walk(evil, tr, [("dead reckoning", "dead-reckoning", res)])
    page = render_replay([w], title=evil)
    assert page.count("</script>") == 2  # the data's and the code's: none from the name
    assert "<script>alert" not in page
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)  # no CDN, no network
    assert "@@PDR_" not in page
    out = square / "evil.html"
    write_replay(out, [w], title=evil)
    data = page_data(out)
    assert data["walks"][0]["name"] == evil and data["title"] == evil
    kinds = [t["kind"] for t in data["walks"][0]["tracks"]]
    assert kinds == ["truth", "dead-reckoning"]


def test_replay_walk_needs_a_track(square):
    from pdr.io import read_trace

    with pytest.raises(ConfigError, match="expected at least one track"):
        replay_walk("w", read_trace(square / "square.pdr.zip"), [])
    with pytest.raises(ConfigError, match="expected at least one walk"):
        render_replay([])


# --------------------------------------------------------------------------- CLI: bad input


def test_cli_bad_compare_is_one_line(square, capsys):
    out = square / "bad.html"
    assert main(["replay", str(square / "square.pdr.zip"), "--compare", "colour=red", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --compare colour=red: expected KEY=VALUE")
    assert not out.exists()


def test_cli_refuses_output_onto_an_input(square, capsys):
    trace = square / "square.pdr.zip"
    before = trace.read_bytes()
    assert main(["replay", str(trace), "--out", str(trace)]) == 2
    assert "refusing to write over the input" in capsys.readouterr().err
    link = square / "link.html"
    link.symlink_to(trace)
    assert main(["replay", str(trace), "--out", str(link)]) == 2
    assert "refusing to write over the input" in capsys.readouterr().err
    assert trace.read_bytes() == before
    assert main(["replay", str(trace), "--out", str(square / "page.png")]) == 2
    assert "expected a .html file" in capsys.readouterr().err


def test_cli_no_truth_replays_the_track_alone(square, capsys):
    out = square / "notruth.html"
    assert main(["replay", str(square / "notruth.pdr.zip"), "--out", str(out)]) == 0
    w = page_data(out)["walks"][0]
    assert [t["kind"] for t in w["tracks"]] == ["dead-reckoning"]
    assert w["tracks"][0]["metrics"]["mean_m"] is None and w["tracks"][0]["metrics"]["steps"] > 20


def test_cli_walk_outside_the_plan_is_drawn_with_a_warning(square, capsys):
    out = square / "far.html"
    assert main(["replay", str(square / "square.pdr.zip"), "--map", str(square / "far.geojson"),
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert re.search(r"warning: .*square.pdr.zip: expected the walk on the floor plan .*far.geojson.*"
                     r"found 100% of its points beyond it; drawn anyway", err)
    w = page_data(out)["walks"][0]
    assert w["plan"] == 0 and len(w["tracks"]) == 2 and w["warnings"]


def test_cli_compare_refused_on_a_trace_is_left_out_with_a_warning(square, capsys):
    out = square / "cmp.html"
    assert main(["replay", str(square / "square.pdr.zip"), "--compare", "heading=os", "--compare", "heading=gyro",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert re.search(r"warning: .*square.pdr.zip: --compare heading=os: .*; not drawn", err)
    w = page_data(out)["walks"][0]
    assert [t["label"] for t in w["tracks"]] == ["truth", "dead reckoning", "heading=gyro"]
    assert main(["replay", str(square / "square.pdr.zip"), "--compare", f"calibration={square / 'no.json'}",
                 "--out", str(out)]) == 2
    assert "no.json" in capsys.readouterr().err


def test_accelerometer_only_walk_has_no_heading_to_draw(square):
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.trace import ACC, Trace

    tr = synth_walk(leg_s=6.0)
    acc = Trace({ACC: tr[ACC]}, tr.metadata, tr.truth)
    res = run_pipeline(acc, PipelineConfig())
    assert res.heading_reference == "none" and len(res) > 10
    out = write_replay(square / "acc.html", [replay_walk("acc", acc, [("dr", "dead-reckoning", res)])])
    t = page_data(out)["walks"][0]["tracks"][1]
    assert set(t["sh"]) == {None} and len(t["st"]) == len(res)


def test_cli_failed_trace_is_listed_and_the_others_written(square, capsys):
    bad = square / "broken.pdr.zip"
    bad.write_bytes(b"not a zip")
    out = square / "two.html"
    assert main(["replay", str(square / "square.pdr.zip"), str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"error: {bad}:" in err and "1 of 2 traces failed" in err
    assert [w["name"] for w in page_data(out)["walks"]] == [str(square / "square.pdr.zip")]


# --------------------------------------------------------------------------- in the browser


@pytest.fixture(scope="module")
def museum(tmp_path_factory):
    """A two-level museum walk (G, 1, G), replayed with --match and --compare heading=compass."""
    d = tmp_path_factory.mktemp("museum")
    trace = d / "museum.pdr.zip"
    assert main(["simulate", "--map", str(MUSEUM), "--levels", "G,1,G", "--out", str(trace)]) == 0
    page = d / "museum.html"
    assert main(["replay", str(trace), "--match", "--compare", "heading=compass", "--out", str(page)]) == 0
    return trace, page


@pytest.fixture(scope="module")
def museum_results(museum):
    """The Python side of the museum page (once per module)."""
    return _results(museum[0])


def _results(trace_path: Path):
    """The Python side of the museum page: truth, dead reckoning, matching, compass heading."""
    from pdr.floorplan import load_floorplan, load_venue
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.position.track import truth_xy

    tr = read_trace(trace_path)
    fp = load_floorplan(MUSEUM)
    tt, txy, _, _ = truth_xy(tr, fp)
    return tr, (tt, txy), {
        "dead reckoning": run_pipeline(tr, PipelineConfig(), fp),
        "map matching": run_pipeline(tr, PipelineConfig(positioner="map-match"), fp, venue=load_venue(MUSEUM)),
        "heading=compass": run_pipeline(tr, PipelineConfig(heading_source="compass"), fp),
    }


def _check_walkers(b, truth, results, t_abs):
    ps = b.js("return window.pdrReplay.walkerPositions()")
    assert [p["label"] for p in ps] == ["truth", *results]
    tt, txy = truth
    want_truth = np.array([np.interp(t_abs, tt, txy[:, 0]), np.interp(t_abs, tt, txy[:, 1])])
    got = {p["label"]: np.array([p["x"], p["y"]]) for p in ps}
    assert np.hypot(*(got["truth"] - want_truth)) < 0.1, t_abs
    for label, res in results.items():
        want = res.position_at(np.array([t_abs]))[0]
        assert np.hypot(*(got[label] - want)) < 0.1, (label, t_abs)
        p = next(p for p in ps if p["label"] == label)
        near = np.abs(res.t_s - t_abs) < 1e-3  # the page keeps step times to 1 ms
        assert int(np.sum(res.t_s <= t_abs - 1e-3)) <= p["steps"] <= int(np.sum(res.t_s <= t_abs + 1e-3))
        if not near.any():
            assert p["steps"] == int(np.sum(res.t_s <= t_abs))
        assert abs(p["error_m"] - np.hypot(*(want - want_truth))) < 0.15
    return ps


def test_page_loads_without_console_errors(browser, museum):
    ready_ms = browser.open(museum[1])
    assert ready_ms < 5000
    logs = [e for e in browser.console() if e["level"] in ("SEVERE", "WARNING")]
    assert logs == []
    assert browser.js("return window.pdrReplay.errors") == []
    assert browser.js("return window.pdrReplay.walks()") == [str(museum[0])]
    # offline: nothing fetched besides the page itself
    assert browser.js("return performance.getEntriesByType('resource').map(e => e.name)") == []


def test_disturbed_stretches_along_the_slider(browser, museum, museum_results):
    _, _, results = museum_results
    dr = results["dead reckoning"]
    assert dr.disturbed is not None and dr.disturbed.any()  # the walk has some: else this tests nothing
    browser.open(museum[1])
    js = browser.js
    spans = js("return window.pdrReplay.disturbed()")
    assert len(spans) == js("return document.querySelectorAll('#bands div').length") >= 1
    steps = dr.t_s[dr.disturbed]
    assert all(any(a - 1e-3 <= t <= b + 1e-3 for a, b in spans) for t in steps)  # every disturbed step marked
    t0, t1 = js("return window.pdrReplay.timeRange()")
    lefts = js("return Array.from(document.querySelectorAll('#bands div')).map(d => parseFloat(d.style.left))")
    assert lefts == pytest.approx([100 * (a - t0) / (t1 - t0) for a, _ in spans], abs=0.01)
    i = int(np.flatnonzero(dr.disturbed)[0])
    t = float(dr.t_s[i]) - 0.01  # during that step
    js("window.pdrReplay.setTime(arguments[0])", t)
    p = next(p for p in js("return window.pdrReplay.walkerPositions()") if p["label"] == "dead reckoning")
    assert p["disturbed"] is True
    assert "disturbed" in js("return document.getElementById('now').textContent")


def test_slider_puts_each_walker_where_position_at_says(browser, museum, museum_results):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    _, truth, results = museum_results
    browser.open(museum[1])
    t0, t1 = browser.js("return window.pdrReplay.timeRange()")
    for f in (0.0, 0.013, 0.25, 0.4, 0.5, 0.71, 0.9, 1.0):
        t = t0 + f * (t1 - t0)
        browser.js("window.pdrReplay.setTime(arguments[0])", t)
        _check_walkers(browser, truth, results, t)
    # the real slider: a click on it moves the time there, and the walkers with it
    slider = browser.driver.find_element(By.ID, "slider")
    w = slider.size["width"]
    ActionChains(browser.driver).move_to_element_with_offset(slider, int(w * 0.3) - w // 2, 0).click().perform()
    t = browser.js("return window.pdrReplay.time()")
    assert t0 + 0.2 * (t1 - t0) < t < t0 + 0.4 * (t1 - t0)
    ps = _check_walkers(browser, truth, results, t)
    assert browser.js("return +document.getElementById('slider').value") == pytest.approx(t - t0, abs=0.02)
    assert any(p["heading_deg"] is not None for p in ps if p["label"] != "truth")


def test_level_switch_shows_the_other_level(browser, museum, museum_results):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    browser.open(museum[1])
    js = browser.js
    assert js("return window.pdrReplay.levels()") == ["G", "1"]
    assert js("return window.pdrReplay.level().name") == "G"
    shown = "return Array.from(document.querySelectorAll('#plans g.level')).filter(g => g.getAttribute('display') !== 'none').map(g => g.getAttribute('data-level'))"  # noqa: E501
    names = "return Array.from(document.querySelectorAll('#plans g.level[display=inline] text')).map(t => t.textContent)"  # noqa: E501
    assert js(shown) == ["0"]
    g_rooms = js(names)
    img_g = np.asarray(browser.screenshot(), dtype=float)
    Select(browser.driver.find_element(By.ID, "level")).select_by_visible_text("1")
    assert js("return window.pdrReplay.level()") == {"index": 1, "name": "1", "ordinal": 1}
    assert js(shown) == ["1"]
    rooms_1 = js(names)
    assert rooms_1 and set(rooms_1) != set(g_rooms)
    img_1 = np.asarray(browser.screenshot(), dtype=float)
    assert np.mean(np.abs(img_1 - img_g) > 30) > 0.001  # the picture changed
    # following the walker: in the middle of the walk the truth is upstairs, and the page goes there
    js("window.pdrReplay.setLevel('G')")
    js("document.getElementById('follow').click()")
    tr, _, _ = museum_results
    up = tr.truth.t_s[np.flatnonzero(tr.truth.floor == 1)]
    js("window.pdrReplay.setTime(arguments[0])", float(np.median(up)))
    assert js("return window.pdrReplay.level().name") == "1"
    ps = js("return window.pdrReplay.walkerPositions()")
    assert ps[0]["floor"] == 1 and ps[0]["visible"]


def test_screenshot_is_not_blank_and_shows_the_tracks(browser, museum, tmp_path):
    browser.open(museum[1])
    t0, t1 = browser.js("return window.pdrReplay.timeRange()")
    browser.js("window.pdrReplay.setTime(arguments[0])", 0.5 * (t0 + t1))
    png = tmp_path / "museum.png"
    img = np.asarray(browser.screenshot(png), dtype=float)
    assert png.stat().st_size > 10_000
    assert img.std() > 20  # not one flat colour
    h, w, _ = img.shape
    stage = img[60:h - 10, 60:int(w * 0.6)]
    for colour in ("#1f6fd1", "#1a9e3f", "#e8590c"):  # dead reckoning, matching, compass: drawn
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)
        assert np.sum(np.abs(stage - rgb).sum(axis=2) < 40) > 50, colour  # a track drawn: tens of pixels at least
    walkable = np.array([0xF1, 0xEE, 0xE4], dtype=float)
    assert np.mean(np.abs(stage - walkable).sum(axis=2) < 6) > 0.05  # the plan is drawn


def test_play_advances_time_and_zoom_changes_the_scale(browser, museum):
    browser.open(museum[1])
    js = browser.js
    t0 = js("return window.pdrReplay.time()")
    js("window.pdrReplay.setSpeed(10); window.pdrReplay.play()")
    time.sleep(0.4)
    js("window.pdrReplay.pause()")
    assert js("return window.pdrReplay.time()") > t0 + 1.0
    w0 = js("return window.pdrReplay.view().w")
    label0 = js("return document.querySelector('#scale text').textContent")
    js("document.getElementById('zin').click(); document.getElementById('zin').click();"
       "document.getElementById('zin').click()")
    assert js("return window.pdrReplay.view().w") == pytest.approx(w0 / 1.5 ** 3)
    assert js("return document.querySelector('#scale text').textContent") != label0
    assert js("return window.pdrReplay.errors") == []


def test_drag_pans_and_wheel_zooms(browser, museum):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    browser.open(museum[1])
    js = browser.js
    v0 = js("return window.pdrReplay.view()")
    stage = browser.driver.find_element(By.ID, "map")
    ActionChains(browser.driver).move_to_element(stage).click_and_hold().move_by_offset(120, 0).release().perform()
    v1 = js("return window.pdrReplay.view()")
    assert v1["x"] < v0["x"] - 1 and v1["w"] == pytest.approx(v0["w"])  # the plan moved right under the cursor
    js("document.getElementById('map').dispatchEvent(new WheelEvent('wheel', {deltaY: -200, clientX: 300, "
       "clientY: 300, bubbles: true, cancelable: true}))")
    assert js("return window.pdrReplay.view().w") < v1["w"] * 0.9
    js("document.getElementById('zall').click()")
    b = js("return JSON.parse(document.getElementById('pdr-data').textContent).plans[0].bounds")
    v = js("return window.pdrReplay.view()")
    assert v["x"] <= b[0] and v["x"] + v["w"] >= b[2] and v["y"] <= -b[3] and v["y"] + v["h"] >= -b[1]


def test_several_walks_picker_and_escaped_names(browser, square, tmp_path):
    evil_dir = tmp_path / 'w<' / 'script><img src=x onerror="window.pwned=1">'
    evil_dir.mkdir(parents=True)
    evil = evil_dir / "walk.pdr.zip"
    evil.write_bytes((square / "square.pdr.zip").read_bytes())
    page = tmp_path / "several.html"
    assert main(["replay", str(evil), str(square / "notruth.pdr.zip"), "--out", str(page)]) == 0
    assert "</script><img" in str(evil)
    browser.open(page)
    js = browser.js
    assert js("return window.pdrReplay.walks()") == [str(evil), str(square / "notruth.pdr.zip")]
    assert js("return window.pwned === undefined && document.querySelectorAll('img').length === 0")
    # the file's name shown, the whole path (with its markup, as text) in the tooltip
    assert js("return document.getElementById('walkname').textContent") == "walk.pdr.zip"
    assert js("return document.getElementById('walkname').title") == str(evil)
    js("window.pdrReplay.setWalk(1)")
    assert js("return document.querySelectorAll('#walk option').length") == 2
    ps = js("return window.pdrReplay.walkerPositions()")
    assert [p["kind"] for p in ps] == ["dead-reckoning"] and ps[0]["error_m"] is None
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, run_pipeline

    res = run_pipeline(read_trace(square / "notruth.pdr.zip"), PipelineConfig())
    t = float(res.t_s[len(res) // 2]) - 0.2
    js("window.pdrReplay.setTime(arguments[0])", t)
    p = js("return window.pdrReplay.walkerPositions()")[0]
    assert np.hypot(p["x"] - res.position_at([t])[0, 0], p["y"] - res.position_at([t])[0, 1]) < 0.1
    assert [e for e in browser.console() if e["level"] == "SEVERE"] == []


def test_microsoft_walks_in_one_page(browser, shared_data, tmp_path):
    walks = sorted((shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))[:2]
    if len(walks) < 2:
        pytest.skip("ms-site1-f1 walks are absent")
    page = tmp_path / "ms.html"
    assert main(["replay", *map(str, walks), "--out", str(page)]) == 0
    browser.open(page)
    js = browser.js
    assert js("return window.pdrReplay.walks().length") == 2
    assert js("return window.pdrReplay.levels()") == ["F1"]
    import argparse

    from pdr.commands._batch import load_inputs
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, run_pipeline

    for i, w in enumerate(walks):
        js("window.pdrReplay.setWalk(arguments[0])", i)
        args = argparse.Namespace(map=None, no_map=False, level=None, t0=None, t1=None)
        tr, fp = load_inputs(str(w), args, read_trace(w))
        res = run_pipeline(tr, PipelineConfig(), fp)
        t0, t1 = js("return window.pdrReplay.timeRange()")
        t = t0 + 0.6 * (t1 - t0)
        js("window.pdrReplay.setTime(arguments[0])", t)
        p = js("return window.pdrReplay.walkerPositions()")[1]
        assert np.hypot(*(np.array([p["x"], p["y"]]) - res.position_at([t])[0])) < 0.1
    assert js("return window.pdrReplay.errors") == []

"""Pictures: the artists drawn (not pixels), and files written by extension."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from shapely.geometry import box

from pdr.cli import main
from pdr.errors import ConfigError
from pdr.floorplan import FloorPlan, load_floorplan
from pdr.view.plots import (
    new_axes,
    plot_error_cdf,
    plot_error_time,
    plot_floorplan,
    plot_track,
    save_figure,
    walk_view,
)
from tests._floorplan_helpers import MAPS


@pytest.fixture(scope="module")
def hall():
    return load_floorplan(MAPS / "hall.geojson")


def test_plot_floorplan_artists(hall) -> None:
    art = plot_floorplan(None, hall)
    assert len(art["walls"].get_segments()) == len(hall.walls)
    assert len(art["doors"].get_segments()) == len(hall.doors) == 1
    assert art["columns"].get_offsets().shape == (29, 2)
    assert art["walkable"].get_path().vertices.shape[0] > 4
    # north arrow: true north is 347.5° on the map, i.e. 12.5° clockwise of +y
    ann = art["north"]
    (x1, y1), (x0, y0) = ann.xy, ann.xyann
    assert np.degrees(np.arctan2(x1 - x0, y1 - y0)) == pytest.approx(12.5)
    ax = art["walls"].axes
    assert ax.get_xlabel() == "x (m)" and ax.get_aspect() == 1.0


def test_plot_track_marks_crossings(hall) -> None:
    track = np.array([[2.0, 2.0], [10.0, 2.0], [10.0, 6.0], [2.0, 6.0], [-3.0, 6.0]])  # the last step leaves
    truth = np.array([[2.0, 2.0], [10.0, 2.5]])
    art = plot_track(None, hall, track, truth)
    assert np.array_equal(np.column_stack(art["track"].get_data()), track)
    assert np.array_equal(np.column_stack(art["truth"].get_data()), truth)
    c = hall.crossings(track)
    assert len(art["crossings"].get_segments()) == int(c.sum()) == 2
    assert np.array_equal(art["crossings"].get_segments()[0], track[np.flatnonzero(c)[0]:][:2])
    assert "floorplan" in art and art["legend"] is not None
    bare = plot_track(None, None, track)
    assert "crossings" not in bare and "truth" not in bare


def test_error_plots() -> None:
    ax = new_axes()
    lines = plot_error_time(ax, [100.0, 101.0, 103.0], [0.0, 1.0, 2.5], label="walk 1")
    assert lines[0].get_xdata().tolist() == [0.0, 1.0, 3.0]  # seconds from the first point
    assert lines[0].get_ydata().tolist() == [0.0, 1.0, 2.5]
    with pytest.raises(ValueError, match="same shape"):
        plot_error_time(None, [1.0, 2.0], [1.0])
    art = plot_error_cdf(None, {"a": [3.0, 1.0, 2.0, np.nan], "b": [0.5]})
    x, y = art["a"].get_data()
    assert x.tolist() == [1.0, 2.0, 3.0] and y.tolist() == pytest.approx([1 / 3, 2 / 3, 1.0])
    assert "median 2.00 m" in art["a"].get_label()
    assert set(plot_error_cdf(None, [1.0, 2.0])) == {"error"}


def test_save_figure(tmp_path, hall) -> None:
    fig = plot_floorplan(None, hall)["walls"].figure
    png = save_figure(fig, tmp_path / "sub" / "hall.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = save_figure(fig, tmp_path / "hall.svg")
    assert b"<svg" in svg.read_bytes()[:2000]
    with pytest.raises(ConfigError, match=r"hall\.jpgx: unknown figure format '\.jpgx'"):
        save_figure(fig, tmp_path / "hall.jpgx")


def test_pdr_map_cli(tmp_path, capsys) -> None:
    fig = tmp_path / "museum.png"
    assert main(["map", str(MAPS / "museum.imdf"), "--plot", str(fig)]) == 0
    out = capsys.readouterr().out
    assert "levels: G, 1" in out and "level 1:" in out and "6 doors" in out and "declination" in out
    assert fig.read_bytes()[:4] == b"\x89PNG"
    assert main(["map", str(MAPS / "office.geojson"), "--json"]) == 0
    import json

    rep = json.loads(capsys.readouterr().out)
    assert rep["map_north_deg"] == 28.0 and rep["format"] == "geojson"
    assert rep["levels"][0]["walkable_area_m2"] == pytest.approx(740.0)
    assert rep["levels"][0]["doors"] == 12 and rep["place"]["origin_lat_deg"] == pytest.approx(37.5013)


def test_check_figure_path_and_output_dir(tmp_path):
    from pdr.view.plots import check_figure_path, check_output_dir

    assert check_figure_path(tmp_path / "a.PNG", "--plot").name == "a.PNG"
    with pytest.raises(ConfigError, match=r"--plot .*f\.xyz: expected a figure file ending in \.png"):
        check_figure_path(tmp_path / "f.xyz", "--plot")
    (tmp_path / "d.png").mkdir()
    with pytest.raises(ConfigError, match="found a folder"):
        check_figure_path(tmp_path / "d.png", "--out")
    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(ConfigError, match="--plot .*file.txt: expected a folder .*found an existing file"):
        check_output_dir(f, "--plot")
    assert check_output_dir(tmp_path / "new", "--plot") == tmp_path / "new"


# --- a track on a large plan: the view, the crossings, the labels -----------------------------------------


@pytest.fixture(scope="module")
def big_plan() -> FloorPlan:
    """A 400 m x 300 m plan with a wall every 20 m (x = 20, 40, ..., 380) from y = 0 to 290."""
    walls = np.array([[[x, 0.0], [x, 290.0]] for x in range(20, 400, 20)], dtype=float)
    return FloorPlan.from_geometry(box(0, 0, 400, 300), walls=walls, name="big")


def _limits(art) -> tuple[tuple[float, float], tuple[float, float]]:
    ax = art["track"].axes
    ax.figure.canvas.draw()  # the equal aspect is applied at draw time
    return ax.get_xlim(), ax.get_ylim()


def _inside(lims, xy) -> bool:
    (x0, x1), (y0, y1) = lims
    xy = np.asarray(xy)
    return bool(np.all((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)))


def test_walk_view_margin() -> None:
    assert walk_view([[0.0, 0.0], [100.0, 10.0]]) == (-15.0, -15.0, 115.0, 25.0)  # 15 % of the larger span
    assert walk_view([[3.0, 4.0], [np.nan, 0.0]]) == (-2.0, -1.0, 8.0, 9.0)  # at least 5 m, NaN rows ignored
    assert walk_view(np.zeros((0, 2))) is None


def test_track_on_a_big_plan_is_zoomed_to_the_walk(big_plan) -> None:
    walk = np.array([[5.0, 5.0], [15.0, 5.0], [15.0, 12.0], [8.0, 14.0]])  # 10 m x 9 m in one corner
    truth = walk + [1.0, 0.5]
    art = plot_track(None, big_plan, walk, truth)
    (x0, x1), (y0, y1) = lims = _limits(art)
    assert _inside(lims, walk) and _inside(lims, truth)
    # the walk plus its margin (5 m here), not the 400 m x 300 m plan; one side grows to the axes' shape
    assert x1 - x0 < 40.0 and y1 - y0 < 40.0
    assert -15.0 < x0 <= 0.0 and -15.0 < y0 <= 0.0
    assert art["track"].axes.get_aspect() == 1.0
    # the plan is drawn around it: all of its walls are there, most of them beyond the view
    assert len(art["floorplan"]["walls"].get_segments()) == len(big_plan.walls)
    # the whole plan on request
    (x0, x1), (y0, y1) = _limits(plot_track(None, big_plan, walk, truth, zoom=False))
    assert x0 <= 0.0 and x1 >= 400.0 and y0 <= 0.0 and y1 >= 300.0


def test_track_on_the_microsoft_plan_is_zoomed_to_the_walk(shared_data) -> None:
    f1 = shared_data / "ms-site1-f1" / "site1" / "F1" / "geojson_map.json"
    assert f1.is_file(), f"{f1}: expected the Microsoft site1/F1 plan in ../shared/data"
    fp = load_floorplan(f1)
    bx0, by0, bx1, by1 = fp.bounds
    assert bx1 - bx0 > 200.0 and by1 - by0 > 150.0  # a large plan
    walk = np.array([[190.0, 12.0], [200.0, 14.0], [205.0, 30.0], [215.0, 45.0]])  # its south-east wing
    art = plot_track(None, fp, walk, walk + 1.0)
    (x0, x1), (y0, y1) = lims = _limits(art)
    assert _inside(lims, walk) and _inside(lims, walk + 1.0)
    assert y1 - y0 < 60.0 and x1 - x0 < 80.0  # the walk is 26 m x 34 m
    assert x0 > bx0 + 100.0 and y1 < by1 - 100.0


def test_a_track_leaving_the_plan_stays_in_view(big_plan, hall) -> None:
    out = np.array([[390.0, 150.0], [398.0, 150.0], [420.0, 160.0], [450.0, 330.0]])  # past the plan's corner
    lims = _limits(plot_track(None, big_plan, out))
    assert _inside(lims, out)
    lims = _limits(plot_track(None, big_plan, out, zoom=False))
    assert _inside(lims, out) and lims[0][0] <= 0.0
    x0, y0, x1, y1 = hall.bounds
    away = np.array([[x0 + 1.0, y0 + 1.0], [x0 - 50.0, y1 + 80.0]])
    assert _inside(_limits(plot_track(None, hall, away)), away)


def test_lines_drawn_after_the_track_widen_the_view(big_plan) -> None:
    """``pdr demo`` draws its other runs after the best one: they are not cut off."""
    walk = np.array([[5.0, 5.0], [15.0, 5.0]])
    art = plot_track(None, big_plan, walk)
    other = np.array([[5.0, 5.0], [60.0, 40.0]])
    art["track"].axes.plot(other[:, 0], other[:, 1], "--")
    assert _inside(_limits(art), other)


def test_45_wall_crossings_are_one_overlay_under_the_track(big_plan) -> None:
    # zigzag across the wall x = 20: 46 points, 45 steps, each crossing it
    y = np.linspace(10.0, 100.0, 46)
    walk = np.column_stack([np.where(np.arange(46) % 2 == 0, 18.0, 22.0), y])
    assert int(big_plan.crossings(walk).sum()) == 45
    art = plot_track(None, big_plan, walk)
    ax = art["track"].axes
    cross = art["crossings"]
    assert len(cross.get_segments()) == 45 and cross in ax.collections
    assert cross.get_label() == "wall crossings: 45"
    assert "wall crossings: 45" in [t.get_text() for t in art["legend"].get_texts()]
    # no marker per crossing: no scatter of 45 points, no 45 extra lines
    assert not any(len(c.get_offsets()) >= 45 for c in ax.collections if c is not cross)
    assert len(ax.lines) <= 3
    # the track line (and the truth) stay on top of the overlay, the overlay on top of the plan
    art = plot_track(None, big_plan, walk, walk + 0.5)
    cross = art["crossings"]
    assert art["track"].get_zorder() > art["truth"].get_zorder() > cross.get_zorder()
    assert cross.get_zorder() > art["floorplan"]["walls"].get_zorder()
    assert art["track"].get_linewidth() < cross.get_linewidth()[0]  # a halo around a thin line
    # without crossings the count still says so
    calm = plot_track(None, big_plan, [[5.0, 5.0], [15.0, 5.0]])
    assert len(calm["crossings"].get_segments()) == 0 and calm["crossings"].get_label() == "wall crossings: 0"
    assert "crossings" not in plot_track(None, big_plan, walk, mark_crossings=False)


def test_empty_and_bare_tracks() -> None:
    art = plot_track(None, None, np.zeros((0, 2)))
    assert "start" not in art and art["track"].get_xydata().shape == (0, 2)
    (x0, x1), _ = _limits(plot_track(None, None, [[100.0, 50.0], [101.0, 50.0]]))
    assert 90.0 < x0 < 100.0 < 101.0 < x1 < 111.0


def _texts_outside(fig) -> list[str]:
    """The drawn texts of ``fig`` (tick labels in view, axis labels, titles, legends, annotations)
    whose window extent leaves the figure's bbox."""
    from matplotlib.text import Text

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    texts = []
    for ax in fig.axes:
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            ticks = axis.get_major_ticks()
            texts += [t.label1 for t, loc in zip(ticks, axis.get_majorticklocs(), strict=False) if lo <= loc <= hi]
            texts.append(axis.label)
        texts += [ax.title, ax._left_title, ax._right_title]
        texts += [a for a in ax.get_children() if isinstance(a, Text) and not a.get_clip_on()]
        if ax.get_legend() is not None:
            texts += ax.get_legend().get_texts()
    texts = [t for t in texts if t.get_visible() and t.get_text()]
    assert len(texts) >= 8
    fb = fig.bbox
    bad = []
    for t in texts:
        e = t.get_window_extent(renderer)
        if e.x0 < fb.x0 - 0.5 or e.y0 < fb.y0 - 0.5 or e.x1 > fb.x1 + 0.5 or e.y1 > fb.y1 + 0.5:
            bad.append(t.get_text())
    return bad


def _png_size(path) -> tuple[int, int]:
    return struct.unpack(">II", path.read_bytes()[16:24])


def test_labels_are_never_cut_off(tmp_path, big_plan, hall) -> None:
    walk = np.array([[5.0, 5.0], [15.0, 5.0], [15.0, 12.0], [-4.0, 14.0]])
    # the figures evaluate and demo make: one track; a track beside its error over time
    art = plot_track(None, big_plan, walk, walk + 0.5, title="a long title: " + "walk " * 8)
    fig = art["track"].figure
    save_figure(fig, tmp_path / "track.png")
    assert _texts_outside(fig) == []
    axes = new_axes((13.0, 5.0), ncols=2)
    plot_track(axes[0], hall, walk, title="hall")
    plot_error_time(axes[1], [0.0, 1.0, 2.0], [0.5, 1.5, 1.0], label="a run")
    save_figure(axes[0].figure, tmp_path / "two.png")
    assert _texts_outside(axes[0].figure) == []
    # plans' room labels beyond the view are clipped to the axes, not drawn over the margins
    labels = plot_track(None, hall, [[2.0, 2.0], [3.0, 2.0]])["floorplan"]["labels"]
    assert labels and all(t.get_clip_on() and t.get_clip_box() is not None for t in labels)
    # a figure made without a layout, its axes filling it: the file is widened to its labels
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    bare = Figure(figsize=(4.0, 3.0))
    FigureCanvasAgg(bare)
    ax = bare.add_axes((0.0, 0.0, 1.0, 1.0))
    plot_error_time(ax, [0.0, 10.0], [0.0, 2000.0])
    w, h = _png_size(save_figure(bare, tmp_path / "bare.png", dpi=100))
    assert w > 400 and h > 300  # tick labels and axis labels are left of and below the axes

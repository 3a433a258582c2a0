"""Pictures: the artists drawn (not pixels), and files written by extension."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.cli import main
from pdr.errors import ConfigError
from pdr.floorplan import load_floorplan
from pdr.plots import new_axes, plot_error_cdf, plot_error_time, plot_floorplan, plot_track, save_figure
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
    assert art["crossings"].get_offsets().shape == (int(hall.crossings(track).sum()), 2) == (2, 2)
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
    from pdr.plots import check_figure_path, check_output_dir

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

"""Figures a newcomer can read (issue 19): legends outside the data, the whole plan in view, time from the start."""

from __future__ import annotations

import numpy as np

from pdr.floorplan import load_floorplan
from pdr.resources import maps_dir
from pdr.view import plots


def test_legend_below_the_data_and_the_whole_plan_in_view():
    fp = load_floorplan(maps_dir() / "hall.geojson")
    track = np.array([[10.0, 5.0], [30.0, 5.0], [30.0, 20.0]])
    ax = plots.new_axes()
    art = plots.plot_track(ax, fp, track, track + 0.5, zoom=False)
    fig = ax.figure
    fig.canvas.draw()
    leg = art["legend"].get_window_extent()
    box = ax.get_window_extent()
    assert leg.y1 <= box.y0  # under the axes: no line of the data is covered
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    b = fp.bounds
    assert x0 <= b[0] and x1 >= b[2] and y0 <= b[1] and y1 >= b[3]  # the whole plan
    assert art["truth"].get_color() == plots.PALETTE[0] and art["track"].get_color() == plots.PALETTE[1]
    zoomed = plots.new_axes()
    plots.plot_track(zoomed, fp, track)
    assert zoomed.get_xlim()[1] < b[2]  # zoom (the default) shows the walk's view


def test_error_time_runs_from_the_recordings_start():
    ax = plots.new_axes()
    (line,) = plots.plot_error_time(ax, np.array([120.0, 121.0, 122.0]), np.array([0.1, 0.2, 0.3]), label="a",
                                    t0_s=100.0)
    np.testing.assert_allclose(line.get_xdata(), [20.0, 21.0, 22.0])
    assert ax.get_xlabel() == "time since the recording's start (s)"
    (second,) = plots.plot_error_time(ax, np.array([120.0, 121.0]), np.array([0.1, 0.2]), label="b", t0_s=100.0)
    assert second.get_color() == plots.PALETTE[1] != line.get_color()

"""The paper's Fig. 5 for any calibration: loci before / after hard iron / after soft iron, azimuth before / after.

Panels: (a) the horizontal magnetic vector (eq. 5), (b) the sensor x, y
values — each raw, after the hard-iron step and after the full correction;
(c) the tilt-compensated azimuth before and after calibration over the
recording; (d) the sensor-value azimuth (eq. 13) before and after.
matplotlib is imported inside (Agg backend); the figure is returned.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pdr.calibration.model import MagCalibration

__all__ = ["plot_calibration"]


def _stages(cal: MagCalibration, mag: np.ndarray, acc: np.ndarray | None):
    from pdr.frames import horizontal_vector_ut

    hard = mag - cal.hard_iron_ut
    full3 = cal.apply(mag)
    xy = (mag[:, :2], hard[:, :2], full3[:, :2])
    hv = None
    if acc is not None:
        raw_h = horizontal_vector_ut(mag, acc)
        hard_h = horizontal_vector_ut(hard, acc)
        if cal.azimuth_input == "horizontal":
            hard_h = hard_h - cal.horizontal_center_ut
        hv = (raw_h, hard_h, cal.horizontal_ut(mag, acc) if cal.azimuth_input != "sensor_xy"
              else horizontal_vector_ut(full3, acc))
    return xy, hv


def _legend_below(ax, **kw) -> None:  # noqa: ANN001
    """The legend under the axes' x label, outside the data (as :func:`pdr.view.plots.legend_outside`)."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=8, frameon=False, **kw)


def plot_calibration(
    cal: MagCalibration,
    mag_ut: np.ndarray,
    acc_mps2: np.ndarray | None = None,
    t_s: np.ndarray | None = None,
    title: str = "",
    path: str | Path | None = None,
    truth_heading_deg: np.ndarray | None = None,
    t0_s: float | None = None,
):
    """Draw the four panels; save to ``path`` when given.

    Parameters
    ----------
    cal : MagCalibration
    mag_ut : (N, 3) raw magnetometer, µT
    acc_mps2 : (N, 3) gravity or None (panels (a), (c) need it)
    t_s : (N,) s, default sample index
    title : str
    path : where to save (PNG), optional
    truth_heading_deg : (N,) optional reference heading drawn in (c)
    t0_s : the recording's start, s (times are drawn from it); default the first of ``t_s``

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pdr.frames import azimuth_from_horizontal_rad

    mag = np.asarray(mag_ut, dtype=np.float64)
    acc = None if acc_mps2 is None else np.asarray(acc_mps2, dtype=np.float64)
    t = np.arange(len(mag)) if t_s is None else np.asarray(t_s) - float(np.asarray(t_s)[0] if t0_s is None else t0_s)
    xy, hv = _stages(cal, mag, acc)
    fig, axes = plt.subplots(2, 2, figsize=(11, 9.5), layout="constrained")
    styles = (("-", "raw"), ("--", "after hard iron"), ("-.", "after hard and soft iron"))
    colours = ("#0072B2", "#D55E00", "#009E73")  # Okabe-Ito (colour-blind safe), as pdr.view.plots
    for ax, loci, name in ((axes[0, 0], hv, "(a) horizontal magnetic vector"), (axes[0, 1], xy, "(b) sensor x, y")):
        ax.set_title(name)
        if loci is None:
            ax.text(0.5, 0.5, "no accelerometer", ha="center", transform=ax.transAxes)
            continue
        for p, (ls, lab), c in zip(loci, styles, colours, strict=True):
            ax.plot(p[:, 0], p[:, 1], ls, lw=0.8, label=lab, color=c)
        ax.plot([0], [0], "k+")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("level right / x (µT)")
        ax.set_ylabel("level forward / y (µT)")
        _legend_below(ax)
    ax = axes[1, 0]
    ax.set_title("(c) azimuth, tilt-compensated (from the level field)")
    if acc is not None and hv is not None:
        ax.plot(t, np.degrees(azimuth_from_horizontal_rad(hv[0])), ".", ms=1.5, color=colours[0],
                label="azimuth before calibration")
        after = cal.heading_deg(mag, acc) if cal.azimuth_input != "sensor_xy" else np.degrees(
            azimuth_from_horizontal_rad(hv[2]))
        ax.plot(t, after, ".", ms=1.5, color=colours[1], label="azimuth after calibration")
        if truth_heading_deg is not None:
            ax.plot(t, truth_heading_deg, ".", color="k", ms=0.8, label="reference")
        _legend_below(ax, markerscale=6)
    ax = axes[1, 1]
    ax.set_title("(d) azimuth from the sensor's x, y alone (phone held flat)")
    ax.plot(t, np.degrees(azimuth_from_horizontal_rad(xy[0])), ".", ms=1.5, color=colours[0],
            label="azimuth before calibration")
    ax.plot(t, np.degrees(azimuth_from_horizontal_rad(xy[2])), ".", ms=1.5, color=colours[1],
            label="azimuth after calibration")
    _legend_below(ax, markerscale=6)
    for ax in axes[1]:
        ax.set_xlabel(("time since the recording's start (s)" if t0_s is not None else "time (s)")
                      if t_s is not None else "sample")
        ax.set_ylabel("magnetic azimuth (deg)")
        ax.set_ylim(0, 360)
    q = cal.quality
    sub = f"method {cal.method}" + (
        f" | field {q.field_ut:.1f} µT ({q.field_kind}), coverage {q.coverage * 100:.0f} % {q.coverage_kind}, "
        f"residual {q.residual_pct:.1f} %, {'accepted' if q.accepted else 'REJECTED'}" if q is not None else "")
    fig.suptitle((title + "\n" if title else "") + sub, fontsize=10)

    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig

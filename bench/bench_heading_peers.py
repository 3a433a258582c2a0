"""Heading peers in one run (issue 22): pdr against the phone's rotation vector, imufusion and VQF, held out.

What it measures (one table)
    - **MS site1, five floors** (B1, F1, F2, F3, F4: ``../shared/data/ms-site1-f1`` and
      ``ms-site1-floors``, one OPPO phone held flat): path error at the waypoints, no map, each walk
      from its first waypoint (:func:`pdr.pipeline.evaluate.evaluate`), pooled per floor: mean / P75 m.
      Every column is pdr's pipeline (steps, strides, start, scoring) with only the heading source
      swapped (``PipelineConfig.heading_source``). The stride profile, the holding offset and the
      phone's gyro yaw bias of each column are fitted **leave-one-floor-out**
      (:func:`pdr.pipeline.profile.fit_profile_traces` on the other four floors' walks, with that
      column's heading; the bias is 0 for a source that does not use pdr's filter), so no floor is
      scored with a constant fitted on it.
    - **BROAD, 13 trials** (``../shared/data/broad``): device heading vs the optical reference,
      offset-removed RMSE ° (the scoring rules of ``bench_provider_broad.py``: movement samples with
      +y within 45° of horizontal, one offset removed from the first 10 s). Nothing is fitted.

Columns
    ``pdr`` = the pipeline's default heading (``auto`` -> ``fusion``, smoothed; on BROAD the
    provider, causal); ``pdr causal`` = the same without the smoothing pass (what the streaming
    provider gives); ``compass`` = pdr's tilt-compensated compass alone (MS: the pipeline's
    ``compass`` source, zero-phase low-passed; BROAD: the azimuth of +y from pdr's own tilt and the
    raw field, causal); ``OS RV`` = the phone's rotation vector (MS only, ``heading_source="os"``);
    ``os-fused`` = pdr's source that keeps the rotation vector's turns and learns its north against
    ``fusion`` (MS only, :mod:`pdr.heading.os_fused`);
    ``imufusion`` (``Ahrs``, magnetic rejection on, settings as ``bench_provider_broad.py``) and
    ``VQF`` (``vqf.VQF``, causal, defaults) fed the very samples pdr reads (the OS-calibrated
    magnetometer on MS, resampled by holding the latest sample onto the pipeline's accelerometer
    clock). ``pdr/best`` = pdr's figure over the best of OS RV, imufusion and VQF (P75 on MS).

Error budget (MS)
    Each column's tracks split by :mod:`pdr.pipeline.budget` (as ``pdr evaluate --budget``): the P75 of
    the track, of its headings less the walk's mean heading error, of its steps walked again with the
    truth's heading (its own strides), and with the truth's stride (its own headings), per held-out floor.

``accuracy_deg`` coverage (target 60–75 %)
    BROAD: share of scored samples whose offset-removed error is within ±1 ``accuracy_deg``. MS has no
    per-sample heading truth: per waypoint segment of at least ``SEG_MIN_M`` m, the error is the
    angle from the track's displacement to the truth's (the segment's mean heading error, holding
    offset included), against the median ``heading_sigma_deg`` of the segment's steps.

``--tune`` (diagnosis): every candidate of :data:`CANDIDATES` (one existing constant of
``FusionConfig`` / ``TiltConfig`` / ``GyroBiasConfig`` changed) scored the same way; per held-out
floor the value is chosen on the other four (mean of their per-floor P75, in-sample profile on
those four), per held-out trial on the other twelve (mean RMSE); prints both held-out tables.

``--tune-os-window 8,14,20,60``: the window of ``os-fused`` (MS) chosen per held-out floor on the
other four, and the held-out P75 with it.

``--diagnose``: on BROAD, pdr's tilt error against the optical up, the compass with the optical
tilt (and how far its mean error moves between rest and motion), the gyroscope's slope and its heading
drift alone in motion (:func:`gyro_only_drift_deg_s`), and pdr's unchanged provider fed the inputs of prototype changes
(:data:`PROTOTYPES`: VQF's causal 6-D tilt as the accelerometer, the gyroscope minus VQF's online
bias; on BROAD also the optical tilt and the field as a raw magnetometer); on MS the prototypes held
out. ``--try GROUP=LABEL[+...]`` scores candidates beside the defaults; ``--tune-base FEED`` chooses
the constants given a prototype; ``--segments WALK`` prints one walk's heading error per waypoint
segment; ``--windows S`` the BROAD errors per window.

Run: PYTHONPATH=$PWD /work/venv/bin/python bench/bench_heading_peers.py [--markdown] [--jobs 2]
     [--floors F1 F3] [--trials 15 32] [--walks] [--windows 10] [--segments WALK ...] [--diagnose]
     [--tune [--tune-base vqf-tilt] [--groups ...]] [--try tilt.tau_s=3 feed=vqf-tilt ...]
(the table: 2 min with --jobs 2 on a 2-core machine, half of it the profile fits; --tune on MS: about 40 min)
(needs ``pip install -e .[bench]``: imufusion, vqf, h5py; and ../shared/data)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _heading_eval as he  # noqa: E402
import bench_provider_broad as broad  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
FLOOR_DIRS = {"B1": "ms-site1-floors", "F1": "ms-site1-f1", "F2": "ms-site1-floors", "F3": "ms-site1-floors",
              "F4": "ms-site1-floors"}
MODEL = "weinberg"
SEG_MIN_M = 3.0
PEERS = ("OS RV", "imufusion", "VQF")
COLUMNS = ("pdr", "pdr causal", "os-fused", "compass", "OS RV", "imufusion", "VQF")

#: the existing constants tried by --tune (one per group, or a pair changed together): (group, label, overrides);
#: overrides go to FusionConfig ("fusion"), TiltConfig ("tilt"), GyroBiasConfig ("gyro_bias", None = off), ProviderConfig ("provider") of the provider
CANDIDATES: list[tuple[str, str, dict]] = [
    ("sigma_compass_deg", "5", {"fusion": {"sigma_compass_deg": 5.0}}),
    ("sigma_compass_deg", "10", {"fusion": {"sigma_compass_deg": 10.0}}),
    ("sigma_compass_deg", "20", {"fusion": {"sigma_compass_deg": 20.0}}),
    ("sigma_compass_deg", "28", {"fusion": {"sigma_compass_deg": 28.0}}),  # steps of √2 about the default 40
    ("sigma_compass_deg", "57", {"fusion": {"sigma_compass_deg": 57.0}}),
    ("sigma_compass_deg", "80", {"fusion": {"sigma_compass_deg": 80.0}}),
    ("sigma_compass_deg", "160", {"fusion": {"sigma_compass_deg": 160.0}}),
    ("sigma_heading", "0.1", {"fusion": {"sigma_heading_deg_per_sqrt_s": 0.1}}),
    ("sigma_heading", "1.0", {"fusion": {"sigma_heading_deg_per_sqrt_s": 1.0}}),
    ("sigma_bias", "0.0015", {"fusion": {"sigma_bias_deg_s_per_sqrt_s": 0.0015}}),
    ("sigma_bias", "0.015", {"fusion": {"sigma_bias_deg_s_per_sqrt_s": 0.015}}),
    ("sigma_bias", "0.05", {"fusion": {"sigma_bias_deg_s_per_sqrt_s": 0.05}}),
    ("sigma_bias", "frozen at 0", {"fusion": {"sigma_bias_deg_s_per_sqrt_s": 1e-6, "initial_bias_sigma_deg_s": 1e-4}}),
    # the filter's yaw-rate bias: its prior after the rest-learnt gyroscope bias and its random walk, jointly (issue 22:
    # frozen it gives BROAD 10 0.31° and 15 0.71°, but 30 and 36 need it; no pair holds leave-one-trial-out)
    ("bias prior/walk", "0.03/0.005", {"fusion": {"initial_bias_sigma_deg_s": 0.03, "sigma_bias_deg_s_per_sqrt_s": 0.005}}),
    ("bias prior/walk", "0.01/0.005", {"fusion": {"initial_bias_sigma_deg_s": 0.01, "sigma_bias_deg_s_per_sqrt_s": 0.005}}),
    ("bias prior/walk", "0.03/0.01", {"fusion": {"initial_bias_sigma_deg_s": 0.03, "sigma_bias_deg_s_per_sqrt_s": 0.01}}),
    ("bias prior/walk", "0.01/0.01", {"fusion": {"initial_bias_sigma_deg_s": 0.01, "sigma_bias_deg_s_per_sqrt_s": 0.01}}),
    ("bias prior/walk", "0.003/0.01", {"fusion": {"initial_bias_sigma_deg_s": 0.003, "sigma_bias_deg_s_per_sqrt_s": 0.01}}),
    ("bias prior/walk", "0.01/0.007", {"fusion": {"initial_bias_sigma_deg_s": 0.01, "sigma_bias_deg_s_per_sqrt_s": 0.007}}),
    ("bias prior/walk", "0.01/0.014", {"fusion": {"initial_bias_sigma_deg_s": 0.01, "sigma_bias_deg_s_per_sqrt_s": 0.014}}),
    ("bias prior/walk", "0.01/0.02", {"fusion": {"initial_bias_sigma_deg_s": 0.01, "sigma_bias_deg_s_per_sqrt_s": 0.02}}),
    ("bias prior/walk", "0.03/0.007", {"fusion": {"initial_bias_sigma_deg_s": 0.03, "sigma_bias_deg_s_per_sqrt_s": 0.007}}),
    ("bias prior/walk", "0.03/0.014", {"fusion": {"initial_bias_sigma_deg_s": 0.03, "sigma_bias_deg_s_per_sqrt_s": 0.014}}),
    # the rest stage's bias handed to the filter (its residual measured 0 with this σ, deg/s) and the prior σ of the
    # heading's drift per radian turned (deg/rad): a rest's bias told apart from a fast rotation's drift
    ("rest bias/turn drift", "0.003/0.005", {"fusion": {"rest_bias_sigma_deg_s": 0.003, "initial_turn_drift_sigma_deg_per_rad": 0.005}}),
    ("rest bias/turn drift", "0.003/0.01", {"fusion": {"rest_bias_sigma_deg_s": 0.003, "initial_turn_drift_sigma_deg_per_rad": 0.01}}),
    ("rest bias/turn drift", "0.003/0.02", {"fusion": {"rest_bias_sigma_deg_s": 0.003, "initial_turn_drift_sigma_deg_per_rad": 0.02}}),
    ("rest bias/turn drift", "0.003/0.03", {"fusion": {"rest_bias_sigma_deg_s": 0.003, "initial_turn_drift_sigma_deg_per_rad": 0.03}}),
    ("rest bias/turn drift", "0.003/0.04", {"fusion": {"rest_bias_sigma_deg_s": 0.003, "initial_turn_drift_sigma_deg_per_rad": 0.04}}),
    ("rest bias/turn drift", "0.01/0.005", {"fusion": {"rest_bias_sigma_deg_s": 0.01, "initial_turn_drift_sigma_deg_per_rad": 0.005}}),
    ("rest bias/turn drift", "0.01/0.01", {"fusion": {"rest_bias_sigma_deg_s": 0.01, "initial_turn_drift_sigma_deg_per_rad": 0.01}}),
    ("rest bias/turn drift", "0.01/0.02", {"fusion": {"rest_bias_sigma_deg_s": 0.01, "initial_turn_drift_sigma_deg_per_rad": 0.02}}),
    ("rest bias/turn drift", "0.01/0.03", {"fusion": {"rest_bias_sigma_deg_s": 0.01, "initial_turn_drift_sigma_deg_per_rad": 0.03}}),
    ("rest bias/turn drift", "0.01/0.04", {"fusion": {"rest_bias_sigma_deg_s": 0.01, "initial_turn_drift_sigma_deg_per_rad": 0.04}}),
    ("rest bias/turn drift", "0.03/0.005", {"fusion": {"rest_bias_sigma_deg_s": 0.03, "initial_turn_drift_sigma_deg_per_rad": 0.005}}),
    ("rest bias/turn drift", "0.03/0.01", {"fusion": {"rest_bias_sigma_deg_s": 0.03, "initial_turn_drift_sigma_deg_per_rad": 0.01}}),
    ("rest bias/turn drift", "0.03/0.02", {"fusion": {"rest_bias_sigma_deg_s": 0.03, "initial_turn_drift_sigma_deg_per_rad": 0.02}}),
    ("rest bias/turn drift", "0.03/0.03", {"fusion": {"rest_bias_sigma_deg_s": 0.03, "initial_turn_drift_sigma_deg_per_rad": 0.03}}),
    ("rest bias/turn drift", "0.03/0.04", {"fusion": {"rest_bias_sigma_deg_s": 0.03, "initial_turn_drift_sigma_deg_per_rad": 0.04}}),
    ("rest bias/turn drift", "0.1/0.005", {"fusion": {"rest_bias_sigma_deg_s": 0.1, "initial_turn_drift_sigma_deg_per_rad": 0.005}}),
    ("rest bias/turn drift", "0.1/0.01", {"fusion": {"rest_bias_sigma_deg_s": 0.1, "initial_turn_drift_sigma_deg_per_rad": 0.01}}),
    ("rest bias/turn drift", "0.1/0.02", {"fusion": {"rest_bias_sigma_deg_s": 0.1, "initial_turn_drift_sigma_deg_per_rad": 0.02}}),
    ("rest bias/turn drift", "0.1/0.03", {"fusion": {"rest_bias_sigma_deg_s": 0.1, "initial_turn_drift_sigma_deg_per_rad": 0.03}}),
    ("rest bias/turn drift", "0.1/0.04", {"fusion": {"rest_bias_sigma_deg_s": 0.1, "initial_turn_drift_sigma_deg_per_rad": 0.04}}),
    # the drift per radian's random walk ((deg/rad)/√s; default 0.0003: its prior's σ back over an hour)
    ("turn drift walk", "0", {"fusion": {"sigma_turn_drift_deg_per_rad_per_sqrt_s": 0.0}}),
    ("turn drift walk", "0.001", {"fusion": {"sigma_turn_drift_deg_per_rad_per_sqrt_s": 0.001}}),
    ("gate_sigma", "2", {"fusion": {"gate_sigma": 2.0}}),
    ("gate_sigma", "5", {"fusion": {"gate_sigma": 5.0}}),
    ("reset_after_s", "4", {"fusion": {"reset_after_s": 4.0}}),
    ("reset_after_s", "30", {"fusion": {"reset_after_s": 30.0}}),
    ("max_field_dev_ut", "6", {"fusion": {"max_field_dev_ut": 6.0}}),
    ("max_field_dev_ut", "25", {"fusion": {"max_field_dev_ut": 25.0}}),
    ("max_dip_dev_deg", "6", {"fusion": {"max_dip_dev_deg": 6.0}}),
    ("max_dip_dev_deg", "25", {"fusion": {"max_dip_dev_deg": 25.0}}),
    # the band about the World Magnetic Model's dip (default 12° smoothed, 25° causal: both in the group)
    ("model_dip_dev_deg", "12", {"fusion": {"model_dip_dev_deg": 12.0}}),
    ("model_dip_dev_deg", "18", {"fusion": {"model_dip_dev_deg": 18.0}}),
    ("model_dip_dev_deg", "25", {"fusion": {"model_dip_dev_deg": 25.0}}),
    ("model_dip_dev_deg", "40", {"fusion": {"model_dip_dev_deg": 40.0}}),
    ("model_dip_dev_deg", "off", {"fusion": {"model_dip_dev_deg": 180.0}}),
    ("dt_s", "0.25", {"fusion": {"dt_s": 0.25}}),
    ("dt_s", "1.0", {"fusion": {"dt_s": 1.0}}),
    ("tumble_sigma_per_rad", "0.02", {"fusion": {"tumble_sigma_per_rad": 0.02}}),
    ("tumble_sigma_per_rad", "0.05", {"fusion": {"tumble_sigma_per_rad": 0.05}}),
    ("tilt.tau_s", "0.3", {"tilt": {"tau_s": 0.3}}),
    ("tilt.tau_s", "3", {"tilt": {"tau_s": 3.0}}),
    ("tilt.tau_s", "10", {"tilt": {"tau_s": 10.0}}),
    ("tilt.acc_band", "0.3", {"tilt": {"acc_band_mps2": 0.3}}),
    ("tilt.acc_band", "3", {"tilt": {"acc_band_mps2": 3.0}}),
    ("tilt.rate_scale", "0.3", {"tilt": {"rate_scale_radps": 0.3}}),
    ("tilt.rate_scale", "3", {"tilt": {"rate_scale_radps": 3.0}}),
    ("gyro_bias", "off", {"gyro_bias": None}),
    ("gyro_bias", "still 0.05", {"gyro_bias": {"still_rate_radps": 0.05}}),
    ("gyro_bias", "still 0.03", {"gyro_bias": {"still_rate_radps": 0.03}}),
    ("gyro_bias", "still 0.1", {"gyro_bias": {"still_rate_radps": 0.1}}),
    ("gyro_bias", "still 0.008", {"gyro_bias": {"still_rate_radps": 0.008}}),
    ("gyro_bias", "tau 5", {"gyro_bias": {"tau_s": 5.0}}),
    ("gyro_bias", "tau 10", {"gyro_bias": {"tau_s": 10.0}}),
    ("gyro_bias", "tau 20", {"gyro_bias": {"tau_s": 20.0}}),
    ("tilt.inertial", "0", {"tilt": {"inertial_tau_s": 0.0}}),
    ("tilt.inertial", "1.5", {"tilt": {"inertial_tau_s": 1.5}}),
    ("tilt.inertial", "5", {"tilt": {"inertial_tau_s": 5.0}}),
    ("tilt.inertial", "8", {"tilt": {"inertial_tau_s": 8.0}}),
    ("tilt.inertial", "12", {"tilt": {"inertial_tau_s": 12.0}}),
    ("tilt.raw_agree", "0", {"tilt": {"raw_agree_deg": 0.0}}),
    ("tilt.raw_agree", "2", {"tilt": {"raw_agree_deg": 2.0}}),
    ("tilt.raw_agree", "4", {"tilt": {"raw_agree_deg": 4.0}}),
    ("tilt.raw_agree", "8", {"tilt": {"raw_agree_deg": 8.0}}),
    ("field_turn_max_deg", "0", {"fusion": {"field_turn_max_deg": 0.0}}),
    ("field_turn_max_deg", "5", {"fusion": {"field_turn_max_deg": 5.0}}),
    ("field_turn_max_deg", "10", {"fusion": {"field_turn_max_deg": 10.0}}),
    ("field_turn_max_deg", "20", {"fusion": {"field_turn_max_deg": 20.0}}),
    ("field_turn_tau_s", "0.5", {"fusion": {"field_turn_tau_s": 0.5}}),
    ("field_turn_tau_s", "3", {"fusion": {"field_turn_tau_s": 3.0}}),
    ("field_turn_tau_s", "10", {"fusion": {"field_turn_tau_s": 10.0}}),
    ("warmup_samples", "50", {"provider": {"warmup_samples": 50}}),
    ("start_wide_bands_s", "0", {"fusion": {"start_wide_bands_s": 0.0}}),
    ("start_wide_bands_s", "5", {"fusion": {"start_wide_bands_s": 5.0}}),
    ("start_wide_bands_s", "10", {"fusion": {"start_wide_bands_s": 10.0}}),
    ("start_wide_bands_s", "20", {"fusion": {"start_wide_bands_s": 20.0}}),
    ("start_wide_bands_s", "30", {"fusion": {"start_wide_bands_s": 30.0}}),
    ("start_wide_bands_s", "60", {"fusion": {"start_wide_bands_s": 60.0}}),
    ("warmup_samples", "150", {"provider": {"warmup_samples": 150}}),
]


# --- the configurations -------------------------------------------------------------------------


def provider_config(overrides: dict | None = None, base=None):  # noqa: ANN001, ANN201
    """``base`` (default ``ProviderConfig()``) with the groups of ``overrides`` replaced field by field."""
    from pdr.heading.provider import ProviderConfig
    from pdr.motion.attitude import GyroBiasConfig

    pc = base or ProviderConfig()
    o = overrides or {}
    ch = {}
    if "fusion" in o:
        ch["fusion"] = dataclasses.replace(pc.fusion, **o["fusion"])
    if "tilt" in o:
        ch["tilt"] = dataclasses.replace(pc.tilt, **o["tilt"])
    if "gyro_bias" in o:
        g = o["gyro_bias"]
        ch["gyro_bias"] = None if g is None else dataclasses.replace(pc.gyro_bias or GyroBiasConfig(), **g)
    ch.update(o.get("provider", {}))  # ProviderConfig's own fields (warmup_samples, ...)
    if o.get("input") == "raw":  # the field given as a raw magnetometer: pdr refines its hard iron online
        ch["magnetometer"] = "raw"
    return dataclasses.replace(pc, **ch)


def _key(overrides: dict) -> str:
    return ";".join(f"{g}={overrides[g]!r}" for g in sorted(overrides))


class ProviderVariantSource:
    """pdr's fused heading (the ``fusion`` source's replay) with the provider's tilt / gyro-bias constants changed.

    The tilt and gyro-bias constants are ``PipelineConfig.heading``'s too (``with_heading``); this
    source also takes a prototype's inputs (``feed``); without overrides it gives the ``fusion``
    source's numbers (checked by :func:`check_variant_source`).
    """

    needs = ("gyroscope", "magnetometer")

    def __init__(self, overrides: dict) -> None:
        self.overrides = {g: v for g, v in overrides.items() if g != "fusion"}
        self.name = "bench-pdr:" + _key(self.overrides)

    def heading(self, ctx):  # noqa: ANN001, ANN201
        from pdr.heading.batch import replay_heading
        from pdr.heading.sources import HeadingTrack, provider_config_for, select_magnetometer
        from pdr.trace import ACC, GYRO

        cfg, tr = ctx.config, ctx.trace
        base = provider_config_for(ctx)  # as pdr.heading.sources builds it for the fusion source
        pc = provider_config(self.overrides, base)
        mt, mv, kind, name = select_magnetometer(tr, cfg, ctx.calibration, ctx.where)
        a, g = tr[ACC], tr[GYRO]
        acc_in, gyro_in = (a.t_s, a.values[:, :3]), (g.t_s, g.values[:, :3])
        if "feed" in self.overrides:  # a prototype's inputs, on the gyroscope's clock
            tg = g.t_s
            gyr, acc = he.fed_inputs(self.overrides["feed"], g.values[:, :3], he.hold_at(tg, a.t_s, a.values[:, :3]),
                                     1.0 / float(np.median(np.diff(tg))))
            acc_in, gyro_in = (tg, acc), (tg, gyr)
        b = replay_heading(acc_in, gyro_in,
                           mag=(mt, mv) if kind == "mag" else None, mag_uncal=(mt, mv) if kind == "mag_uncal" else None,
                           config=pc, place=ctx.place, calibration=ctx.calibration if kind == "mag_uncal" else None,
                           floorplan=ctx.floorplan, smooth=cfg.fusion.smooth)
        return HeadingTrack(t_s=b.t_s, heading_rad=b.heading_rad, reference=b.reference, source=self.name,
                            magnetometer=name, accuracy_deg=b.accuracy_deg, disturbed=b.disturbed)


class PeerSource:
    """A peer AHRS (``imufusion`` or ``vqf``) as a pipeline heading source: the tracked axis under its attitude."""

    needs = ("gyroscope", "magnetometer")

    def __init__(self, peer: str) -> None:
        self.peer = peer
        self.name = f"bench-{peer}"

    def heading(self, ctx):  # noqa: ANN001, ANN201
        from pdr.heading.provider import ProviderConfig, resolve_reference
        from pdr.heading.sources import HeadingTrack, select_magnetometer
        from pdr.trace import ACC, GYRO

        cfg, tr, t = ctx.config, ctx.trace, ctx.t_s
        mt, mv, kind, name = select_magnetometer(tr, cfg, ctx.calibration, ctx.where)
        if kind == "mag_uncal":
            mv = ctx.calibration.apply(mv)
        a, g = tr[ACC], tr[GYRO]
        acc = he.hold_at(t, a.t_s, a.values[:, :3])
        gyr = he.hold_at(t, g.t_s, g.values[:, :3])
        mag = he.hold_at(t, mt, mv)
        run = he.run_imufusion if self.peer == "imufusion" else he.run_vqf
        q, dist = run(gyr, acc, mag, ctx.fs_hz)
        h = he.axis_heading_rad(q, ctx.axis_device)
        d = cfg.declination
        pc = ProviderConfig(when_utc=ctx.when_utc, map_north_deg=cfg.map_north_deg,
                            declination_deg=float(d) if isinstance(d, (int, float)) and not isinstance(d, bool) else None,
                            apply_declination=d is not None and ctx.place is not None)
        ref, label, _, _ = resolve_reference(pc, ctx.place, ctx.floorplan)
        off = math.radians(ref.offset_from_magnetic_deg(label))
        return HeadingTrack(t_s=t, heading_rad=h + off, reference=label, source=self.name, magnetometer=name,
                            disturbed=dist)


def register_sources(overrides_list: list[dict]) -> None:
    """The bench's heading sources in pdr's registry (each process registers its own)."""
    from pdr.heading.sources import HEADING_SOURCES, register_heading_source

    for peer in ("imufusion", "vqf"):
        if f"bench-{peer}" not in HEADING_SOURCES:
            register_heading_source(PeerSource(peer))
    for o in overrides_list:
        s = ProviderVariantSource(o)
        if s.overrides and s.name not in HEADING_SOURCES:
            register_heading_source(s)


def pipeline_config(column: str, overrides: dict | None = None):  # noqa: ANN201
    """The PipelineConfig of a column (``pdr`` / ``pdr causal`` may carry a candidate's overrides)."""
    from pdr.heading.fusion import FusionConfig
    from pdr.pipeline.run import PipelineConfig

    o = dict(overrides or {})
    pipe = o.pop("pipeline", {})  # PipelineConfig's own fields (--tune-accuracy: walking_sigma_deg)
    fusion = dataclasses.replace(FusionConfig(), **o.get("fusion", {}))
    if column == "pdr causal":
        fusion = dataclasses.replace(fusion, smooth=False)
    if column in ("pdr", "pdr causal"):
        rest = {g: v for g, v in o.items() if g != "fusion"}
        src = ProviderVariantSource(rest).name if rest else "auto"
        return dataclasses.replace(PipelineConfig(heading_source=src).with_heading(fusion=fusion), **pipe)
    if column.startswith("os-fused-"):  # --tune-os-window: the source with another window
        from pdr.heading.sources import HEADING_SOURCES, OSFusedSource, register_heading_source

        if column not in HEADING_SOURCES:
            register_heading_source(OSFusedSource(float(column[len("os-fused-"):]), name=column))
        return PipelineConfig(heading_source=column)
    src = {"compass": "compass", "OS RV": "os", "os-fused": "os-fused", "imufusion": "bench-imufusion",
           "VQF": "bench-vqf"}[column]
    return PipelineConfig(heading_source=src)


# --- MS site1 -----------------------------------------------------------------------------------

MS: dict = {}  # floor -> (traces, floorplans, names); filled before the pool forks
PROFILE = ["full"]  # "full"; "no-gyro" (--no-gyro-profile: a new phone's gyro defaults); "none" (--no-profile)


def gyro_scaled(trace, k: float):  # noqa: ANN001, ANN201
    """``trace`` with both gyroscope streams (calibrated, uncalibrated) multiplied by ``1 + k``: a phone's scale error."""
    if k == 0.0:
        return trace
    s = dict(trace.sensors)
    for name in ("gyroscope", "gyroscope_uncalibrated"):
        if name in s:
            s[name] = dataclasses.replace(s[name], values=np.asarray(s[name].values) * (1.0 + k))
    return dataclasses.replace(trace, sensors=s)


def ms_decimated(trace, n: int):  # noqa: ANN001, ANN201
    """``trace`` with every stream averaged over blocks of ``n`` samples (a phone sampling ``n`` times slower)."""
    if n <= 1:
        return trace
    def pick(x):  # noqa: ANN001, ANN202 - a per-sample column (bias, accuracy) at each block's last sample
        return None if x is None else np.asarray(x)[n - 1: (len(x) // n) * n: n]

    s = {k: dataclasses.replace(v, t_s=he.block_means(v.t_s, n), values=he.block_means(v.values, n), bias=pick(v.bias),
                                accuracy=pick(v.accuracy)) for k, v in trace.sensors.items()}
    return dataclasses.replace(trace, sensors=s)


def broad_decimated(tr, n: int):  # noqa: ANN001, ANN201
    """A BROAD trial at 1 / ``n`` of its rate: the IMU averaged over blocks of ``n`` (odd), the reference at their centres."""
    if n <= 1:
        return tr
    k = len(tr.t_s) // n
    mid = np.arange(k) * n + n // 2
    return dataclasses.replace(tr, rate_hz=tr.rate_hz / n, t_s=tr.t_s[mid], acc_mps2=he.block_means(tr.acc_mps2, n),
                               gyr_rads=he.block_means(tr.gyr_rads, n), mag_ut=he.block_means(tr.mag_ut, n),
                               quat_wxyz=tr.quat_wxyz[mid], movement=tr.movement[mid])


def load_ms(floors: list[str], gyro_scale_error: float = 0.0, decimate: int = 1) -> None:
    from pdr.floorplan import find_microsoft_map, load_floorplan
    from pdr.io import read_trace

    for fl in floors:
        files = sorted((SHARED / FLOOR_DIRS[fl] / "site1" / fl / "path_data_files").glob("*.txt"))
        fp = load_floorplan(find_microsoft_map(files[0]))
        MS[fl] = ([ms_decimated(gyro_scaled(read_trace(f), gyro_scale_error), decimate) for f in files], [fp] * len(files),
                  [f.stem for f in files])


def segment_errors(trace, res, fp) -> dict[str, np.ndarray]:  # noqa: ANN001
    """Per waypoint segment of >= SEG_MIN_M m: mid time s, length m, error deg (truth − track direction),
    median σ deg and share of steps flagged disturbed."""
    from pdr.position.track import truth_xy

    tt, txy, _, _ = truth_xy(trace, fp)
    est = res.position_at(tt)
    dt_, de = np.diff(txy, axis=0), np.diff(est, axis=0)
    ok = (np.hypot(*dt_.T) >= SEG_MIN_M) & (np.hypot(*de.T) > 0.5)
    ang = np.degrees(np.arctan2(dt_[:, 0], dt_[:, 1]) - np.arctan2(de[:, 0], de[:, 1]))
    err = np.mod(ang + 180.0, 360.0) - 180.0
    sig, dist = np.full(len(err), np.nan), np.full(len(err), np.nan)
    st = np.asarray(res.t_s)
    for k in np.flatnonzero(ok):
        inside = (st > tt[k]) & (st <= tt[k + 1])
        if res.heading_sigma_deg is not None and inside.any():
            sig[k] = np.median(np.asarray(res.heading_sigma_deg)[inside])
        if res.disturbed is not None and inside.any():
            dist[k] = np.mean(np.asarray(res.disturbed)[inside])
    mid = 0.5 * (tt[:-1] + tt[1:]) - tt[0]
    return {"t_s": mid[ok], "len_m": np.hypot(*dt_.T)[ok], "err_deg": err[ok], "sigma_deg": sig[ok],
            "disturbed": dist[ok]}


def fold_profile(cfg, held: str):  # noqa: ANN001, ANN201
    """The stride profile (holding offset, the phone's gyro bias and scale) fitted on every floor but ``held``.

    ``--no-gyro-profile``: no gyro bias or scale fitted; ``--no-profile``: None (pdr's defaults, a walker with no truth).
    """
    from pdr.pipeline.profile import fit_profile_traces

    if PROFILE[0] == "none":
        return None
    train = [(tr, fp) for fl, (trs, fps, _) in MS.items() if fl != held for tr, fp in zip(trs, fps, strict=True)]
    return fit_profile_traces([a for a, _ in train], cfg, MODEL, [b for _, b in train], fit_heading_offset=True,
                              fit_gyro_bias=PROFILE[0] == "full")


def ms_task(args: tuple) -> dict:
    """One column (with a candidate's overrides) on one held-out floor: held-out stats, inner stats on the others."""
    from pdr.pipeline.budget import error_budget
    from pdr.pipeline.evaluate import evaluate
    from pdr.pipeline.run import run_pipeline

    column, overrides, held, inner = args
    register_sources([overrides or {}])
    cfg = pipeline_config(column, overrides)
    t0 = time.perf_counter()
    prof = fold_profile(cfg, held)
    trs, fps, names = MS[held]
    res = [run_pipeline(tr, cfg, fp, None, prof) for tr, fp in zip(trs, fps, strict=True)]
    ev = evaluate(trs, res, floorplans=fps)
    bud = error_budget(trs, res, fps)
    segs = [segment_errors(tr, r, fp) for tr, r, fp in zip(trs, res, fps, strict=True)]
    err = np.concatenate([s["err_deg"] for s in segs])
    sig = np.concatenate([s["sigma_deg"] for s in segs])
    cov, n_cov = he.coverage(err, sig)
    out = {"mean_m": ev.pooled["mean_m"], "p75_m": ev.pooled["p75_m"], "coverage": cov, "n_cov": n_cov,
           "seg_err_deg": err, "seg_sigma_deg": sig, "budget_p75_m": {v: st["p75_m"] for v, st in bud.pooled.items()},
           "seg_rms_deg": float(np.sqrt(np.mean(err**2))) if err.size else float("nan"),
           "offset_deg": prof.heading_offset_deg if prof else 0.0,
           "gyro": (prof.gyro_bias_deg_s, prof.gyro_scale) if prof else (0.0, 1.0),
           "walks": [(n, r.stats["mean_m"], r.stats["p75_m"]) for n, r in zip(names, ev.rows, strict=True)],
           "segments": dict(zip(names, segs, strict=True)),
           "errors_m": np.concatenate([r.err_m for r in ev.rows]), "walk_errors_m": [r.err_m for r in ev.rows]}
    if inner:  # the other floors scored in-sample with the same profile: what a choice may look at
        p75 = []
        for fl, (ftr, ffp, _) in MS.items():
            if fl == held:
                continue
            e = evaluate(ftr, [run_pipeline(tr, cfg, fp, None, prof) for tr, fp in zip(ftr, ffp, strict=True)],
                         floorplans=ffp)
            p75.append(e.pooled["p75_m"])
        out["inner_p75_m"] = float(np.mean(p75))
    out["time_s"] = time.perf_counter() - t0
    return out


# --- BROAD --------------------------------------------------------------------------------------

BROAD: dict = {}  # name -> (Trial, optical heading, mask)


def load_broad(names: list[str], gyro_scale_error: float = 0.0, decimate: int = 1) -> None:
    for n in names:
        tr = broad_decimated(broad.load(n), decimate)
        if gyro_scale_error:
            tr = dataclasses.replace(tr, gyr_rads=tr.gyr_rads * (1.0 + gyro_scale_error))
        ref, mask = broad.optical_reference(tr)
        BROAD[n] = (tr, ref, mask)


def _place(t_s: np.ndarray, rate_hz: float, n: int, t_est: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.full(n, np.nan)
    out[np.round(np.asarray(t_est) * rate_hz).astype(int)] = v
    return out


def broad_pdr(tr, overrides: dict | None = None):  # noqa: ANN001, ANN201
    """(device heading deg, accuracy deg, compass deg, disturbed) of the provider replayed over a trial (batch = stream)."""
    from pdr.frames import azimuth_of_device_axis_rad
    from pdr.heading.batch import replay_heading

    o = overrides or {}
    feed = o.get("feed")
    if feed == "optical-tilt":  # an oracle: the optical reference's up as the accelerometer (where tracked)
        up, ok = optical_up(tr)
        gyr, acc = tr.gyr_rads, np.where(ok[:, None], he.G0_MPS2 * up, tr.acc_mps2)
    elif feed:
        gyr, acc = he.fed_inputs(feed, tr.gyr_rads, tr.acc_mps2, tr.rate_hz)
    else:
        gyr, acc = tr.gyr_rads, tr.acc_mps2
    raw = o.get("input") == "raw"
    b = replay_heading((tr.t_s, acc), (tr.t_s, gyr), None if raw else (tr.t_s, tr.mag_ut),
                       mag_uncal=(tr.t_s, tr.mag_ut) if raw else None, config=provider_config(o))
    n = len(tr.t_s)
    sel = b.valid
    dev = _place(tr.t_s, tr.rate_hz, n, b.t_s[sel], np.degrees(b.device_heading_rad[sel]))
    sig = _place(tr.t_s, tr.rate_hz, n, b.t_s[sel], b.accuracy_deg[sel])
    j = np.round(b.t_s * tr.rate_hz).astype(int)
    comp = azimuth_of_device_axis_rad(b.up, tr.mag_ut[j], np.array([0.0, 1.0, 0.0]))
    dist = _place(tr.t_s, tr.rate_hz, n, b.t_s, b.disturbed.astype(float)) > 0.5
    return dev, sig, _place(tr.t_s, tr.rate_hz, n, b.t_s, np.degrees(comp)), dist


def optical_up(tr) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """(world up in the device frame from the optical attitude (N, 3), tracked (N,) bool)."""
    q = tr.quat_wxyz
    ok = np.all(np.isfinite(q), axis=1)
    return he.rotation_rows(np.where(ok[:, None], q, [1.0, 0.0, 0.0, 0.0]))[:, 2, :], ok


def pdr_up(tr) -> np.ndarray:  # noqa: ANN001
    """pdr's tilt (unit up, device frame) at every sample of a trial (NaN before it starts)."""
    from pdr.heading.batch import replay_heading

    b = replay_heading((tr.t_s, tr.acc_mps2), (tr.t_s, tr.gyr_rads), (tr.t_s, tr.mag_ut))
    out = np.full((len(tr.t_s), 3), np.nan)
    out[np.round(b.t_s * tr.rate_hz).astype(int)] = b.up
    return out


def broad_task(args: tuple) -> dict:
    """The columns (or one candidate of pdr) on one trial: RMSE, coverage, per-sample errors."""
    name, overrides, columns = args
    tr, ref, mask = BROAD[name]
    out: dict = {}
    t0 = time.perf_counter()
    if "pdr" in columns:
        dev, acc, comp, dist = broad_pdr(tr, overrides)
        s = broad.score(dev, ref, mask, tr, 0.0, {"disturbed": dist})
        out["pdr"] = s.rmse_deg
        out["coverage"] = he.coverage(s.err_deg[mask], acc[mask])
        out["acc"] = acc[mask]
        out["err"] = {"pdr": s}
        if "compass" in columns:
            sc = broad.score(comp, ref, mask, tr, 0.0)
            out["compass"], out["err"]["compass"] = sc.rmse_deg, sc
    for col, run in (("imufusion", he.run_imufusion), ("VQF", he.run_vqf)):
        if col in columns:
            q, _ = run(tr.gyr_rads, tr.acc_mps2, tr.mag_ut, tr.rate_hz)
            s = broad.score(np.degrees(he.axis_heading_rad(q, (0.0, 1.0, 0.0))), ref, mask, tr, 0.0)
            out[col], out.setdefault("err", {})[col] = s.rmse_deg, s
    out["n"] = int(mask.sum())
    out["time_s"] = time.perf_counter() - t0
    return out


# --- running ------------------------------------------------------------------------------------


def pool_map(fn, tasks: list, jobs: int) -> list:  # noqa: ANN001
    """``fn`` over ``tasks``, in ``jobs`` forked processes (the loaded data inherited), in order."""
    if jobs <= 1 or len(tasks) <= 1:
        return [fn(t) for t in tasks]
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as ex:
        return list(ex.map(fn, tasks))


def held_out_floor_errors(cfg, held: str) -> list[np.ndarray]:  # noqa: ANN001
    """Each walk's waypoint errors on floor ``held``, m, with the profile and holding offset fitted on the other floors."""
    from pdr.pipeline.evaluate import evaluate
    from pdr.pipeline.run import run_pipeline

    prof = fold_profile(cfg, held)
    trs, fps, _ = MS[held]
    ev = evaluate(trs, [run_pipeline(tr, cfg, fp, None, prof) for tr, fp in zip(trs, fps, strict=True)], floorplans=fps)
    return [np.asarray(r.err_m) for r in ev.rows]


def floors_by_candidate(fn, candidates: list, jobs: int) -> dict:  # noqa: ANN001
    """Every MS floor loaded, then ``fn((candidate, floor)) -> (candidate, floor, value)`` over all pairs: {(candidate, floor): value}."""
    load_ms([f for f in FLOOR_DIRS if f not in MS])  # before the pool forks (as loaded: --gyro-scale-error kept)
    return {(c, f): v for c, f, v in pool_map(fn, [(c, f) for c in candidates for f in FLOOR_DIRS], jobs)}


def check_variant_source(floor: str) -> float:
    """Largest |Δ| (deg) between the ``fusion`` source and :class:`ProviderVariantSource` without overrides, one walk."""
    from pdr.pipeline.run import PipelineConfig, run_pipeline

    register_sources([])
    tr, fp = MS[floor][0][0], MS[floor][1][0]
    a = run_pipeline(tr, PipelineConfig(), fp)
    src = ProviderVariantSource({"tilt": {}})  # an empty override: the defaults, through the bench's source
    from pdr.heading.sources import HEADING_SOURCES, register_heading_source

    if src.name not in HEADING_SOURCES:
        register_heading_source(src)
    b = run_pipeline(tr, PipelineConfig(heading_source=src.name), fp)
    return float(np.max(np.abs(np.mod(a.heading_deg - b.heading_deg + 180.0, 360.0) - 180.0)))


def fmt(v: float, nd: int = 2) -> str:
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.{nd}f}"


def render(head: list[str], body: list[list[str]], markdown: bool) -> str:
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" if i == 0 else "---:" for i in range(len(head))) + "|"]
        return "\n".join(out + ["| " + " | ".join(b) + " |" for b in body])
    wid = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    return "\n".join("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, wid, strict=True)))
                     for r in [head, *body])


def ms_rows(ms: dict[str, dict[str, dict]], floors: list[str]) -> list[list[str]]:
    """Per floor and the mean over floors: 'mean / P75' per column, pdr / best peer (P75), coverage."""
    rows = []
    for fl in [*floors, "mean"]:
        if fl == "mean":
            val = {c: (np.mean([ms[c][f]["mean_m"] for f in floors]), np.mean([ms[c][f]["p75_m"] for f in floors]))
                   for c in ms}
            cov = np.mean([ms["pdr"][f]["coverage"] for f in floors]) if "pdr" in ms else float("nan")
            name = f"MS mean over {len(floors)} floors"
            n = sum(len(ms["pdr"][f]["walks"]) for f in floors) if "pdr" in ms else 0
        else:
            val = {c: (ms[c][fl]["mean_m"], ms[c][fl]["p75_m"]) for c in ms}
            cov = ms["pdr"][fl]["coverage"] if "pdr" in ms else float("nan")
            name, n = f"MS {fl}", len(next(iter(ms.values()))[fl]["walks"])
        cells = [f"{fmt(val[c][0])} / {fmt(val[c][1])}" if c in val else "n/a" for c in COLUMNS]
        r, best = he.ratio(val["pdr"][1], {p: val[p][1] for p in PEERS if p in val}) if "pdr" in val else (np.nan, "")
        rows.append([name, f"{n} walks", *cells, f"{fmt(r)} ({best})" if best else "n/a",
                     f"{cov * 100:.0f} %" if np.isfinite(cov) else "n/a"])
    return rows


def broad_rows(br: dict[str, dict], trials: list[str]) -> list[list[str]]:
    rows = []
    for t in [*trials, "mean"]:
        if t == "mean":
            val = {c: float(np.mean([br[x][c] for x in trials])) for c in COLUMNS if c in br[trials[0]]}
            cov, n = he.coverage(np.concatenate([br[x]["err"]["pdr"].err_deg[BROAD[x][2]] for x in trials]),
                                 np.concatenate([br[x]["acc"] for x in trials])) if "pdr" in val else (np.nan, 0)
            name, ns = f"BROAD mean over {len(trials)} trials", ""
        else:
            val = {c: br[t][c] for c in COLUMNS if c in br[t]}
            cov = br[t]["coverage"][0] if "coverage" in br[t] else float("nan")
            name, ns = f"BROAD {t}", f"{br[t]['n']} scored"
        cells = [fmt(val[c]) if c in val else "n/a" for c in COLUMNS]
        r, best = he.ratio(val["pdr"], {p: val[p] for p in PEERS if p in val}) if "pdr" in val else (np.nan, "")
        rows.append([name, ns, *cells, f"{fmt(r)} ({best})" if best else "n/a",
                     f"{cov * 100:.0f} %" if np.isfinite(cov) else "n/a"])
    return rows


def _pooled(coverages: list[tuple[float, int]]) -> float:
    """The coverage of all samples from (coverage, samples) per unit."""
    return sum(c * n for c, n in coverages) / sum(n for _, n in coverages)


def tune_accuracy(floors: list[str], trials: list[str], jobs: int, markdown: bool) -> None:
    """``FusionConfig.accuracy_scale`` (BROAD, leave-one-trial-out) and ``walking_sigma_deg`` (MS, leave-one-floor-out).

    Both from the filter's own σ (``accuracy_scale`` 1, ``walking_sigma_deg`` 0). BROAD: per held-out
    trial, k = the factor that puts 68.27 % of the other trials' device-heading errors within k σ; its
    coverage on the trial. MS (pdr causal, per waypoint segment): with k the median of the BROAD folds,
    per held-out floor the s for which hypot(k σ, s) covers 68.27 % of the other floors' segments (a
    0.25° grid); its coverage on the floor.
    """
    raw = {"fusion": {"accuracy_scale": 1.0}}
    br = dict(zip(trials, pool_map(broad_task, [(t, raw, ("pdr",)) for t in trials], jobs), strict=True))
    bu = {t: (br[t]["err"]["pdr"].err_deg[BROAD[t][2]], br[t]["acc"]) for t in trials}
    rows, ks, pooled = [], [], []
    for t in trials:
        k = he.coverage_scale(np.concatenate([bu[x][0] for x in trials if x != t]),
                              np.concatenate([bu[x][1] for x in trials if x != t]))
        c, n = he.coverage(bu[t][0], k * bu[t][1])
        ks.append(k)
        pooled.append((c, n))
        rows.append([f"BROAD {t[:2]}", f"k {k:.3f}", f"{c * 100:.0f} %"])
    k_med = float(np.median(ks))
    mtasks = [("pdr causal", {**raw, "pipeline": {"walking_sigma_deg": 0.0}}, fl, False) for fl in floors]
    ms = {fl: r for (_, _, fl, _), r in zip(mtasks, pool_map(ms_task, mtasks, jobs), strict=True)}
    grid = np.arange(0.0, 30.01, 0.25)
    mpooled = []
    for fl in floors:
        e = np.concatenate([ms[x]["seg_err_deg"] for x in floors if x != fl])
        sg = np.concatenate([ms[x]["seg_sigma_deg"] for x in floors if x != fl])
        covs = np.array([he.coverage(e, np.hypot(k_med * sg, w))[0] for w in grid])
        w = float(grid[int(np.argmin(np.abs(covs - 0.6827)))])
        c, n = he.coverage(ms[fl]["seg_err_deg"], np.hypot(k_med * ms[fl]["seg_sigma_deg"], w))
        mpooled.append((c, n))
        rows.append([f"MS {fl}", f"s {w:.2f}°", f"{c * 100:.0f} %"])
    print(f"\naccuracy_deg calibrated, held out: BROAD k (device heading) chosen on the other trials, median "
          f"{k_med:.3f}, pooled coverage {_pooled(pooled) * 100:.1f} %; MS s (walking direction, with that k) chosen "
          f"on the other floors, pooled coverage {_pooled(mpooled) * 100:.1f} % (target 60–75 %)")
    print(render(["unit", "fitted on the others", "held-out coverage"], rows, markdown))


def tune_os_window(windows: list[float], floors: list[str], jobs: int, markdown: bool) -> None:
    """os-fused's window per held-out floor: chosen by the mean P75 of the other floors (their own profile)."""
    cols = [f"os-fused-{w:g}" for w in windows]
    tasks = [(c, None, fl, True) for c in cols for fl in floors]
    out = {(t[0], t[2]): r for t, r in zip(tasks, pool_map(ms_task, tasks, jobs), strict=True)}
    body = []
    for fl in floors:
        best = min(cols, key=lambda c: out[(c, fl)]["inner_p75_m"])
        body.append([fl, *(f"{out[(c, fl)]['p75_m']:.2f}" for c in cols), best[len("os-fused-"):],
                     f"{out[(best, fl)]['mean_m']:.2f} / {out[(best, fl)]['p75_m']:.2f}"])
    print("\nos-fused offset window, leave-one-floor-out: held-out P75 m per window; the window chosen on the other "
          "floors (mean of their P75) and the held-out mean / P75 with it")
    print(render(["floor", *(f"W {w:g} s" for w in windows), "chosen W s", "held-out mean / P75"], body, markdown))


def run_table(floors: list[str], trials: list[str], jobs: int) -> tuple[dict, dict]:
    """Every column on every held-out floor and trial: ``ms[column][floor]``, ``br[trial][column]``."""
    tasks = [(c, None, fl, False) for c in COLUMNS for fl in floors]
    ms: dict[str, dict[str, dict]] = {}
    for (c, _, fl, _), r in zip(tasks, pool_map(ms_task, tasks, jobs), strict=True):
        ms.setdefault(c, {})[fl] = r
    btasks = [(t, None, ("pdr", "compass", "imufusion", "VQF")) for t in trials]
    br = dict(zip(trials, pool_map(broad_task, btasks, jobs), strict=True))
    return ms, br


def significance_line(ms: dict, floors: list[str]) -> str:
    """Per floor and pooled, a column's P75 less a peer's, m, with a 95 % paired bootstrap interval over the walks."""
    parts = []
    for col, peer in (("pdr", "OS RV"), ("pdr", "compass"), ("pdr", "VQF"), ("pdr causal", "VQF")):
        if col not in ms or peer not in ms:
            continue
        units = [(f, [f]) for f in floors] + ([("all", floors)] if len(floors) > 1 else [])
        cells = []
        for name, fls in units:  # "all": every walk of every floor, each with its own held-out profile
            d, lo, hi = he.paired_p75_difference([e for f in fls for e in ms[col][f]["walk_errors_m"]],
                                                 [e for f in fls for e in ms[peer][f]["walk_errors_m"]])
            cells.append(f"{name} {d:+.2f} [{lo:+.2f}, {hi:+.2f}]")
        parts.append(f"{col} − {peer}: " + ", ".join(cells))
    return ("MS P75 of a column less a peer's, m, with a 95 % interval (a paired bootstrap over the walks, 2000 draws):\n  "
            + "\n  ".join(parts))


def accuracy_report(ms: dict, br: dict, floors: list[str], trials: list[str], markdown: bool) -> None:
    """``accuracy_deg`` against the error: coverage, median σ, RMS error, and one scale k chosen leave-one-out."""
    units: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for f in floors:
        units[f"MS {f}"] = (ms["pdr causal"][f]["seg_err_deg"], ms["pdr causal"][f]["seg_sigma_deg"])
    for t in trials:
        units[f"BROAD {t[:2]}"] = (br[t]["err"]["pdr"].err_deg[BROAD[t][2]], br[t]["acc"])
    if not units:
        return
    lo = {}
    for group in ("MS", "BROAD"):
        sub = {u: v for u, v in units.items() if u.startswith(group)}
        if len(sub) > 1:
            lo.update(he.held_out_coverage(sub))
    body = []
    for u, (e, s) in units.items():
        c, n = he.coverage(e, s)
        k, c_lo = lo.get(u, (float("nan"), float("nan")))
        body.append([u, f"{n}", f"{c * 100:.0f} %", fmt(float(np.nanmedian(s)), 1),
                     fmt(float(np.sqrt(np.nanmean(e[np.isfinite(s)] ** 2))), 1), fmt(he.coverage_scale(e, s)),
                     fmt(k), f"{c_lo * 100:.0f} %" if np.isfinite(c_lo) else "n/a"])
    for group in ("MS", "BROAD"):
        sub = [v for u, v in units.items() if u.startswith(group)]
        if sub:
            e, s = np.concatenate([v[0] for v in sub]), np.concatenate([v[1] for v in sub])
            c, n = he.coverage(e, s)
            body.append([f"{group} all", f"{n}", f"{c * 100:.0f} %", fmt(float(np.nanmedian(s)), 1),
                         fmt(float(np.sqrt(np.nanmean(e[np.isfinite(s)] ** 2))), 1), fmt(he.coverage_scale(e, s)), "", ""])
    print("\naccuracy_deg (pdr causal on MS: per waypoint segment; the provider on BROAD: per scored sample): "
          "coverage of |error| <= σ (target 60–75 %), median σ, RMS error, the k that would give 68 %, and k chosen "
          "on the other floors / trials with the held-out coverage of k σ\n")
    print(render(["unit", "n", "coverage", "median σ °", "RMS error °", "k for 68 %", "k (others)",
                  "held-out coverage k σ"], body, markdown))


def _sigma_dist(seg: dict, t_s: float) -> list[str]:
    j = np.flatnonzero(np.isclose(seg["t_s"], t_s))
    if not j.size:
        return ["-", "-"]
    d = seg["disturbed"][j[0]]
    return [fmt(seg["sigma_deg"][j[0]], 1), f"{d * 100:.0f} %" if np.isfinite(d) else "n/a"]


def _err_by_t(seg: dict) -> dict[float, float]:
    """A walk's segment errors (deg) by their mid time rounded to 1 ms: how the columns' segments are matched."""
    return dict(zip(np.round(seg["t_s"], 3).tolist(), seg["err_deg"].tolist(), strict=True))


def segments_table(ms: dict, floors: list[str], walk: str, markdown: bool) -> str:
    """One walk's waypoint segments: each column's heading error (truth − track direction, deg), pdr's σ and disturbed share."""
    fl = next((f for f in floors if walk in ms["pdr"][f]["segments"]), None)
    if fl is None:
        return f"\n--segments: no walk {walk!r} on the floors run"
    sg = {c: ms[c][fl]["segments"][walk] for c in COLUMNS}
    p, pc = sg["pdr"], sg["pdr causal"]
    by_t = {c: _err_by_t(sg[c]) for c in COLUMNS}
    body = [[f"{p['t_s'][i]:.0f}", f"{p['len_m'][i]:.1f}",
             *(f"{by_t[c][t]:+.1f}" if t in by_t[c] else "-" for c in COLUMNS for t in [round(float(p["t_s"][i]), 3)]),
             *_sigma_dist(pc, float(p["t_s"][i]))] for i in range(len(p["t_s"]))]
    return (f"\n{fl} {walk}: per waypoint segment (>= {SEG_MIN_M:g} m), heading error ° (truth − track direction, "
            "held-out holding offset included)\n"
            + render(["t s", "len m", *COLUMNS, "pdr causal σ °", "disturbed"], body, markdown))


#: --by-time: the bins of a waypoint segment's mid time from the walk's first truth point, s
BY_TIME_EDGES_S = (0.0, 5.0, 10.0, 20.0, 40.0, math.inf)


def by_time_table(ms: dict, floors: list[str], markdown: bool) -> str:
    """Each column's segment heading error RMS (deg) by the segment's time into its walk, pooled over the floors.

    Where a causal heading loses to the smoothed one or a peer: the start of a walk (its first compass
    fixes, no later data to correct them) or later (refusals, drift).
    """
    edges = BY_TIME_EDGES_S
    # the segments every column scored (a column's segment counts only where its track moved): the same set for all
    t_mid, err = [], {c: [] for c in COLUMNS}
    for f in floors:
        for walk in ms["pdr"][f]["segments"]:
            at = {c: _err_by_t(ms[c][f]["segments"][walk]) for c in COLUMNS}
            common = sorted(set.intersection(*(set(a) for a in at.values())))
            t_mid.extend(common)
            for c in COLUMNS:
                err[c].extend(at[c][t] for t in common)
    t_mid = np.array(t_mid)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (t_mid >= lo) & (t_mid < hi)
        cells = [fmt(float(np.sqrt(np.mean(np.asarray(err[c])[sel] ** 2))), 1) if sel.any() else "-" for c in COLUMNS]
        rows.append([f"{lo:g}-{hi:g}", str(int(sel.sum())), *cells])
    return ("\nMS segment heading error RMS (deg) by the segment's mid time into its walk, pooled over "
            f"{', '.join(floors)} (held out)\n" + render(["time s", "segments", *COLUMNS], rows, markdown))


def try_candidates(names: list[str], floors: list[str], trials: list[str], jobs: int, ms: dict, br: dict) -> None:
    """Named candidates (``GROUP=LABEL`` of :data:`CANDIDATES` or ``feed=F``, several joined by ``+``) held out beside the defaults."""
    table = {f"{g}={lab}": o for g, lab, o in CANDIDATES} | {f"feed={o['feed']}": o for _, o in PROTOTYPES}
    for name in names:
        bad = [n for n in name.split("+") if n not in table]
        if bad:
            raise SystemExit(f"--try: expected one of {', '.join(table)}, found {bad[0]!r}")
        o = merge([table[n] for n in name.split("+")])
        if floors:
            tasks = [(col, o, f, False) for col in ("pdr", "pdr causal") for f in floors]
            got = pool_map(ms_task, tasks, jobs)
            for i, col in enumerate(("pdr", "pdr causal")):
                rs = got[i * len(floors):(i + 1) * len(floors)]
                d = [ms[col][f] for f in floors]
                print(f"MS {col} + {name} (default), mean / P75 m: " + ", ".join(
                    f"{f} {fmt(r['mean_m'])} / {fmt(r['p75_m'])} ({fmt(x['mean_m'])} / {fmt(x['p75_m'])})"
                    for f, r, x in zip(floors, rs, d, strict=True))
                      + f"; mean {fmt(np.mean([r['mean_m'] for r in rs]))} / {fmt(np.mean([r['p75_m'] for r in rs]))} "
                      f"({fmt(np.mean([x['mean_m'] for x in d]))} / {fmt(np.mean([x['p75_m'] for x in d]))})")
        if trials:
            got = pool_map(broad_task, [(t, o, ("pdr",)) for t in trials], jobs)
            print(f"BROAD pdr + {name} (default), RMSE °: " + ", ".join(
                f"{t[:2]} {fmt(r['pdr'])} ({fmt(br[t]['pdr'])})" for t, r in zip(trials, got, strict=True))
                  + f"; mean {fmt(np.mean([r['pdr'] for r in got]))} ({fmt(np.mean([br[t]['pdr'] for t in trials]))})")


# --- --tune: the leave-one-out choice of existing constants -------------------------------------


def _groups() -> dict[str, list[tuple[str, dict]]]:
    """group -> [(label, overrides)], the default first."""
    g: dict[str, list[tuple[str, dict]]] = {}
    for grp, label, o in CANDIDATES:
        g.setdefault(grp, [("default", {})]).append((label, o))
    return g


def merge(parts: list[dict]) -> dict:
    """Overrides of several groups in one (each group changes its own fields)."""
    out: dict = {}
    for o in parts:
        for grp, v in o.items():
            if isinstance(v, dict) and isinstance(out.get(grp), dict):
                out[grp] = {**out[grp], **v}
            else:  # a value of its own (a feed, gyro_bias None) or the group's first
                out[grp] = dict(v) if isinstance(v, dict) else v
    return out


def tune(floors: list[str], trials: list[str], jobs: int, markdown: bool, ms: dict, br: dict,
         base: dict | None = None, only: list[str] | None = None, column: str = "pdr") -> None:
    """Per group of :data:`CANDIDATES`: the value chosen without the held-out unit, and its held-out figure.

    ``base``: overrides every candidate starts from (a prototype's ``feed``: constants chosen given
    that change; the "default" row is then the prototype alone); ``only``: these groups; ``column``:
    the MS column tuned (``pdr causal``: the streaming provider's constants; BROAD is always the provider).
    """
    groups = {g: [(lab, merge([base or {}, o])) for lab, o in v] for g, v in _groups().items() if not only or g in only}
    cands = [("default", "default", dict(base or {}))] + [(g, lab, o) for g in groups for lab, o in groups[g][1:]]
    if floors:
        tasks = [(column, o, fl, True) for _, _, o in cands for fl in floors]
        got = pool_map(ms_task, tasks, jobs)
        res = {(g, lab): {fl: got[i * len(floors) + j] for j, fl in enumerate(floors)}
               for i, (g, lab, _) in enumerate(cands)}
        _report(groups, res, floors, "MS", "P75 m", lambda r: r["p75_m"], lambda r: r["inner_p75_m"], markdown,
                lambda merged: pool_map(ms_task, [(column, merged[fl], fl, False) for fl in floors], jobs),
                lambda r: r["p75_m"], extra=lambda r: r["mean_m"])
    if trials:
        tasks = [(t, o, ("pdr",)) for _, _, o in cands for t in trials]
        got = pool_map(broad_task, tasks, jobs)
        res = {(g, lab): {t: got[i * len(trials) + j] for j, t in enumerate(trials)} for i, (g, lab, _) in enumerate(cands)}
        _report(groups, res, trials, "BROAD", "RMSE °", lambda r: r["pdr"], None, markdown,
                lambda merged: pool_map(broad_task, [(t, merged[t], ("pdr",)) for t in trials], jobs),
                lambda r: r["pdr"])


def _report(groups, res, units, what, unit_label, held, inner, markdown, run_merged, merged_value,  # noqa: ANN001, PLR0913
            extra=None) -> None:  # noqa: ANN001
    """Print the per-group held-out table and the combined choice's."""
    base = {u: held(res[("default", "default")][u]) for u in units}
    head = ["group", *(f"{u[:2] if what == 'BROAD' else u}" for u in units), f"mean held-out {unit_label}",
            "vs default", "best single value (in-sample mean)"]
    body, chosen = [], {u: [] for u in units}
    for g, opts in groups.items():
        labels = [lab for lab, _ in opts]
        keyed = {lab: res[("default", "default") if lab == "default" else (g, lab)] for lab in labels}
        if inner is None:  # nothing fitted inside: the choice is the mean over the other units
            pick = he.leave_one_out({lab: {u: held(keyed[lab][u]) for u in units} for lab in labels})
        else:  # the other units scored with the profile fitted on them (the held-out floor not seen)
            pick = {u: min(labels, key=lambda lab, u=u: inner(keyed[lab][u])) for u in units}
        vals = [held(keyed[pick[u]][u]) for u in units]
        for u in units:
            chosen[u].append(dict(opts)[pick[u]])
        allmean = {lab: float(np.mean([held(keyed[lab][u]) for u in units])) for lab in labels}
        best = min(allmean, key=allmean.get)
        body.append([g, *(f"{pick[u]}: {fmt(v)}" for u, v in zip(units, vals, strict=True)), fmt(float(np.mean(vals))),
                     f"{float(np.mean(vals)) / float(np.mean(list(base.values()))):.3f}",
                     f"{best} ({fmt(allmean[best])}; default {fmt(allmean['default'])})"])
    print(f"\n{what}: pdr with one existing constant chosen leave-one-out (value: held-out {unit_label}); "
          f"default held-out mean {fmt(float(np.mean(list(base.values()))))}\n")
    print(render(head, body, markdown))
    merged = {u: merge(chosen[u]) for u in units}
    got = run_merged(merged)
    print(f"\n{what}: every group's leave-one-out choice at once (held-out {unit_label}; choice per held-out unit)")
    for u, r in zip(units, got, strict=True):
        ex = f", mean {fmt(extra(r))} m (default {fmt(extra(res[('default', 'default')][u]))})" if extra else ""
        print(f"  {u}: {fmt(merged_value(r))} (default {fmt(base[u])}){ex}; chosen {_key(merged[u]) or 'defaults'}")
    m = float(np.mean([merged_value(r) for r in got]))
    print(f"  mean {fmt(m)} vs default {fmt(float(np.mean(list(base.values()))))}")


# --- --diagnose: why pdr loses where it does ------------------------------------------------------

#: prototypes of changes to the heading step, fed from outside pdr (no pdr code changed)
PROTOTYPES: list[tuple[str, dict]] = [
    ("VQF's tilt (acc := g0·up of VQF 6-D)", {"feed": "vqf-tilt"}),
    ("VQF's online gyro bias (gyro − b)", {"feed": "vqf-bias"}),
    ("both", {"feed": "vqf-both"}),
]
BROAD_ONLY: list[tuple[str, dict]] = [
    ("optical tilt (oracle)", {"feed": "optical-tilt"}),
    ("field as raw: online hard iron", {"input": "raw"}),
]


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0)))


def _circ_mean_deg(e_deg: np.ndarray) -> float:
    a = np.radians(e_deg[np.isfinite(e_deg)])
    return float(np.degrees(np.arctan2(np.sin(a).mean(), np.cos(a).mean()))) if a.size else float("nan")


def compass_motion_shift_deg(tr, ref: np.ndarray, comp_deg: np.ndarray) -> float:  # noqa: ANN001
    """The compass's mean error over the movement minus its mean error at rest (both where +y is near level), deg.

    An offset of the compass that comes with the motion (an orientation-dependent calibration residual, a lag):
    no filter that trusts the compass can remove it, and it decides whether a gyro drift is corrected or doubled.
    """
    _, level = broad.optical_reference(dataclasses.replace(tr, movement=np.ones_like(tr.movement)))
    err = np.mod(comp_deg - ref + 180.0, 360.0) - 180.0
    return _circ_mean_deg(err[level & tr.movement]) - _circ_mean_deg(err[level & ~tr.movement])


def gyro_only_drift_deg_s(tr, ref: np.ndarray, mask: np.ndarray) -> float:  # noqa: ANN001
    """Slope (deg/s) of the device heading of the gyroscope alone against the optical one, over the scored samples.

    The attitude is the optical one at the first movement sample, then the gyroscope minus its mean over the rest
    before the movement (the last 20 s, less the final second), integrated sample by sample: the sensor's own
    drift in motion, with no filter of pdr's in between.
    """
    q_o = tr.quat_wxyz
    mv = np.flatnonzero(tr.movement & np.all(np.isfinite(q_o), axis=1))
    if mv.size < 2:
        return float("nan")
    i0 = mv[0]
    rest = ~tr.movement[:i0] & (tr.t_s[:i0] > tr.t_s[i0] - 20.0) & (tr.t_s[:i0] < tr.t_s[i0] - 1.0)
    bias = tr.gyr_rads[:i0][rest].mean(axis=0) if rest.any() else np.zeros(3)
    half = 0.5 * (tr.gyr_rads[i0:] - bias) / tr.rate_hz  # half-angle increments, body frame
    ang = np.linalg.norm(half, axis=1)
    sc = np.where(ang > 0, np.sin(ang) / np.where(ang > 0, ang, 1.0), 1.0)
    dq = np.column_stack([np.cos(ang), half * sc[:, None]]).tolist()
    w, x, y, z = q_o[i0]
    q = np.empty((len(dq), 4))
    for k, (a, b, c, d) in enumerate(dq):  # q <- q * dq (sequential: a cumulative product)
        q[k] = w, x, y, z
        w, x, y, z = w * a - x * b - y * c - z * d, w * b + x * a + y * d - z * c, w * c - x * d + y * a + z * b, \
            w * d + x * c - y * b + z * a
    h = np.degrees(he.axis_heading_rad(q, (0.0, 1.0, 0.0)))
    sel = mask[i0:]
    e = np.degrees(np.unwrap(np.radians(np.mod(h - ref[i0:] + 180.0, 360.0) - 180.0)[sel]))
    return float(np.polyfit(tr.t_s[i0:][sel], e, 1)[0]) if e.size > 2 else float("nan")


def broad_diag_task(name: str, windows_s: float | None = None) -> list[str]:
    """One trial: tilt errors, the compass with the optical tilt, the gyroscope's scale; the prototypes' RMSE."""
    from pdr.frames import azimuth_of_device_axis_rad

    tr, ref, mask = BROAD[name]
    up_o, ok = optical_up(tr)
    up_p = pdr_up(tr)
    up_v, _ = he.vqf_tilt_and_bias(tr.gyr_rads, tr.acc_mps2, tr.rate_hz)
    m = mask & ok & np.all(np.isfinite(up_p), axis=1)
    e_p, e_v = _angle_deg(up_p[m], up_o[m]), _angle_deg(up_v[m], up_o[m])
    comp_o = np.degrees(azimuth_of_device_axis_rad(np.where(ok[:, None], up_o, [0.0, 0.0, 1.0]), tr.mag_ut,
                                                   np.array([0.0, 1.0, 0.0])))
    rc = broad.score(comp_o, ref, mask, tr, 0.0).rmse_deg
    slope = broad.verify(tr).split("gyro/optical-rate slope ")[1].split(", det")[0]
    cells = [f"{fmt(np.sqrt(np.mean(e_p**2)), 1)} / {fmt(np.percentile(e_p, 95), 1)}",
             f"{fmt(np.sqrt(np.mean(e_v**2)), 1)} / {fmt(np.percentile(e_v, 95), 1)}", fmt(rc), slope,
             fmt(compass_motion_shift_deg(tr, ref, comp_o)), fmt(gyro_only_drift_deg_s(tr, ref, mask), 3)]
    scores = {}
    for lab, o in [("pdr", {}), *PROTOTYPES, *BROAD_ONLY]:
        dev, _, _, dist = broad_pdr(tr, o)
        scores[lab] = broad.score(dev, ref, mask, tr, 0.0, {"disturbed": dist})
        if o:
            cells.append(fmt(scores[lab].rmse_deg))
    if windows_s:  # how the error of pdr and of pdr with VQF's tilt evolves
        lab = PROTOTYPES[0][0]
        print(broad.windows(name, tr.t_s, tr.movement, {"pdr": scores["pdr"], "pdr+VQF tilt": scores[lab]}, windows_s))
    return cells


def diagnose(floors: list[str], trials: list[str], jobs: int, markdown: bool, ms: dict, br: dict,
             windows_s: float | None = None) -> None:
    """BROAD: where the error comes from, and what each prototype would give; MS: the prototypes held out."""
    if trials:
        cells = [broad_diag_task(t, windows_s) for t in trials] if windows_s else pool_map(broad_diag_task, trials, jobs)
        head = ["trial", "pdr", "VQF", "pdr tilt err RMS / P95 °", "VQF tilt err °", "compass w/ optical tilt",
                "gyro/optical slope", "compass in motion − at rest °", "gyro alone drift °/s",
                *(f"pdr + {lab}" for lab, _ in PROTOTYPES + BROAD_ONLY)]
        body = [[t[:2], fmt(br[t]["pdr"]), fmt(br[t]["VQF"]), *c] for t, c in zip(trials, cells, strict=True)]
        means = [fmt(float(np.mean([float(c[k]) for c in cells]))) for k in range(6, len(cells[0]))]
        mean_abs = [fmt(float(np.mean([abs(float(c[k])) for c in cells])), nd) for k, nd in ((4, 2), (5, 3))]
        body.append(["mean (of |·| for the shift and the drift)", fmt(float(np.mean([br[t]["pdr"] for t in trials]))),
                     fmt(float(np.mean([br[t]["VQF"] for t in trials]))), "", "",
                     fmt(float(np.mean([float(c[2]) for c in cells]))), "", *mean_abs, *means])
        print("\nBROAD diagnosis: tilt error vs the optical up (scored samples), the compass azimuth with the "
              "optical tilt (the field's own error; its mean in motion less its mean at rest), the gyroscope's slope "
              "against the optical body rate and its heading drift alone (rest bias, optical start), "
              "and pdr's RMSE ° with each prototype's inputs (nothing fitted)\n")
        print(render(head, body, markdown))
    if floors:
        tasks = [(col, o, fl, False) for col in ("pdr", "pdr causal") for _, o in PROTOTYPES for fl in floors]
        got = pool_map(ms_task, tasks, jobs)
        head = ["MS (held-out mean / P75 m)", *floors, "mean over floors"]
        body = []
        for col in ("pdr", "pdr causal"):
            body.append([f"{col} (default)", *(f"{fmt(ms[col][f]['mean_m'])} / {fmt(ms[col][f]['p75_m'])}"
                                               for f in floors),
                         f"{fmt(np.mean([ms[col][f]['mean_m'] for f in floors]))} / "
                         f"{fmt(np.mean([ms[col][f]['p75_m'] for f in floors]))}"])
            for lab, o in PROTOTYPES:
                rs = [r for (c, oo, _, _), r in zip(tasks, got, strict=True) if c == col and oo is o]
                body.append([f"{col} + {lab}", *(f"{fmt(r['mean_m'])} / {fmt(r['p75_m'])}" for r in rs),
                             f"{fmt(np.mean([r['mean_m'] for r in rs]))} / {fmt(np.mean([r['p75_m'] for r in rs]))}"])
        best = {f: min(ms[p][f]["p75_m"] for p in PEERS) for f in floors}
        body.append(["best peer P75", *(fmt(best[f]) for f in floors), fmt(float(np.mean(list(best.values()))))])
        print("\nMS diagnosis: pdr with each prototype's inputs, stride profile and holding offset leave-one-floor-out\n")
        print(render(head, body, markdown))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--floors", nargs="+", choices=list(FLOOR_DIRS), default=list(FLOOR_DIRS))
    ap.add_argument("--trials", nargs="+", help="BROAD trial stems or numbers; default all")
    ap.add_argument("--no-ms", action="store_true")
    ap.add_argument("--no-broad", action="store_true")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="processes (fork)")
    ap.add_argument("--walks", action="store_true", help="also the per-walk mean error of every column")
    ap.add_argument("--segments", nargs="+", metavar="WALK", help="MS: per waypoint segment of these walks, "
                    "each column's heading error and pdr's σ / disturbed share")
    ap.add_argument("--by-time", action="store_true", help="MS: each column's segment heading error by the "
                    "segment's time into its walk (where a causal heading loses)")
    ap.add_argument("--windows", type=float, metavar="S", help="BROAD: each column's error per S-second window")
    ap.add_argument("--gyro-scale-error", type=float, default=0.0, metavar="K",
                    help="every gyroscope sample multiplied by 1 + K for every column (a phone's scale error, "
                         "e.g. 0.005); default 0")
    ap.add_argument("--decimate-ms", type=int, default=1, metavar="N",
                    help="MS: every stream averaged over blocks of N samples for every column (50 Hz / N: a slower phone)")
    ap.add_argument("--decimate-broad", type=int, default=1, metavar="N",
                    help="BROAD: the IMU averaged over blocks of N (odd) samples, the reference at their centres (286 Hz / N)")
    ap.add_argument("--no-profile", action="store_true",
                    help="MS: no profile fitted at all (pdr's default strides, no holding offset, no gyro bias or scale)")
    ap.add_argument("--no-gyro-profile", action="store_true",
                    help="MS: the profile fits no gyro bias or scale (a phone pdr has no walks with truth of: 0 and 1)")
    ap.add_argument("--tune", action="store_true", help="the leave-one-out choice of existing constants (slow)")
    ap.add_argument("--tune-base", choices=["vqf-tilt", "vqf-bias", "vqf-both"],
                    help="--tune with this prototype's inputs under every candidate")
    ap.add_argument("--try", dest="try_", nargs="+", metavar="GROUP=LABEL",
                    help="score these candidates held out beside the defaults (e.g. tilt.tau_s=3, feed=vqf-tilt)")
    ap.add_argument("--groups", nargs="+", help="--tune: only these groups of CANDIDATES")
    ap.add_argument("--tune-column", choices=["pdr", "pdr causal"], default="pdr",
                    help="--tune: the MS column whose constants are chosen (BROAD is always the provider)")
    ap.add_argument("--diagnose", action="store_true", help="tilt, field and gyro errors; prototypes of changes")
    ap.add_argument("--tune-accuracy", action="store_true",
                    help="accuracy_scale leave-one-trial-out on BROAD, then walking_sigma_deg leave-one-floor-out on MS")
    ap.add_argument("--tune-os-window", metavar="S,S,...", help="MS: os-fused's offset window chosen leave-one-floor-out "
                    "among these (s; inf allowed): the held-out P75 of each floor with the window chosen on the others")
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    PROFILE[0] = "none" if a.no_profile else ("no-gyro" if a.no_gyro_profile else "full")
    floors = [] if a.no_ms else list(a.floors)
    trials = [] if a.no_broad else broad.trial_names(a.trials)
    # every floor: a held-out floor's profile is fitted on the other four
    load_ms(list(FLOOR_DIRS) if floors else [], a.gyro_scale_error, a.decimate_ms)
    load_broad(trials, a.gyro_scale_error, a.decimate_broad)
    if a.decimate_ms > 1 or a.decimate_broad > 1:
        print(f"every stream averaged over blocks of {a.decimate_ms} (MS) / {a.decimate_broad} (BROAD) samples (--decimate)")
    if a.gyro_scale_error:
        print(f"every gyroscope sample multiplied by {1.0 + a.gyro_scale_error:g} (--gyro-scale-error)")
    if floors:
        d = check_variant_source(floors[0])
        print(f"bench source without overrides vs the fusion source: max |Δ heading| {d:.1e}° ({floors[0]}, one walk)")
    ms, br = run_table(floors, trials, a.jobs)
    head = ["floor / trial", "n", *COLUMNS, "pdr/best peer", "pdr accuracy_deg coverage"]
    body = (ms_rows(ms, floors) if floors else []) + (broad_rows(br, trials) if trials else [])
    print("\nHeld-out figures. MS: path error mean / P75 m, no map; stride profile, holding offset and gyro yaw bias fitted "
          "leave-one-floor-out (the other floors' walks, each column with its own heading). BROAD: device-heading "
          "RMSE °, nothing fitted (one offset removed per trial from its first 10 s).\n")
    print(render(head, body, a.markdown))
    if floors:
        allp = {c: np.concatenate([ms[c][f]["errors_m"] for f in floors]) for c in ms}
        print("\nMS all walks pooled, mean / P75 m: " + ", ".join(
            f"{c} {allp[c].mean():.2f} / {np.percentile(allp[c], 75):.2f}" for c in COLUMNS if c in allp))
        print("MS segment heading error RMS (deg; track vs truth direction per waypoint segment >= "
              f"{SEG_MIN_M:g} m), per floor: " + "; ".join(
                  f"{c} " + " ".join(fmt(ms[c][f]["seg_rms_deg"], 1) for f in floors) for c in COLUMNS if c in ms))
        print("MS holding offset fitted per fold (deg): " + "; ".join(
            f"{c} " + " ".join(f"{ms[c][f]['offset_deg']:+.1f}" for f in floors) for c in COLUMNS if c in ms))
        print("MS gyro bias deg/s / scale fitted per fold: " + "; ".join(
            f"{c} " + " ".join(f"{ms[c][f]['gyro'][0]:+.2f}/{ms[c][f]['gyro'][1]:.3f}" for f in floors)
            for c in ("pdr", "pdr causal") if c in ms))
        print(significance_line(ms, floors))
        print("MS error budget, P75 m per floor (pdr.pipeline.budget: each column's steps walked again with the truth's "
              "heading, with the truth's stride, or with the walk's mean heading error removed: tracked/offset removed/truth heading/truth stride): " + "; ".join(
                  f"{c} " + " ".join("/".join(fmt(ms[c][f]["budget_p75_m"][v]) for v in (
                      "tracked", "heading offset removed", "truth heading", "truth stride"))
                                     for f in floors) for c in ("pdr", "OS RV", "compass") if c in ms))
        cc = ms["pdr causal"]
        print("MS accuracy_deg coverage, pdr causal: " + ", ".join(f"{f} {cc[f]['coverage'] * 100:.0f} %" for f in floors)
              + f"; segments counted per floor: {', '.join(str(ms['pdr'][f]['n_cov']) for f in floors)}")
    accuracy_report(ms, br, floors, trials, a.markdown)
    if a.walks and floors:
        for f in floors:
            print(f"\n{f}: mean error per walk, m (held-out)")
            print(render(["walk", *COLUMNS], [[w[0], *(fmt(ms[c][f]["walks"][i][1]) for c in COLUMNS)]
                                              for i, w in enumerate(ms["pdr"][f]["walks"])], a.markdown))
    for w in a.segments or []:
        print(segments_table(ms, floors, w, a.markdown))
    if a.by_time and floors:
        print(by_time_table(ms, floors, a.markdown))
    if a.windows and trials:
        for t in trials:
            tr = BROAD[t][0]
            print(broad.windows(t, tr.t_s, tr.movement, br[t]["err"], a.windows))
    if a.try_:
        try_candidates(a.try_, floors, trials, a.jobs, ms, br)
    if a.diagnose:
        diagnose(floors, trials, a.jobs, a.markdown, ms, br, a.windows)
    if a.tune_accuracy and floors and trials:
        tune_accuracy(floors, trials, a.jobs, a.markdown)
    if a.tune_os_window and floors:
        tune_os_window([float(x) for x in a.tune_os_window.split(",")], floors, a.jobs, a.markdown)
    if a.tune:
        tune(floors, trials, a.jobs, a.markdown, ms, br, {"feed": a.tune_base} if a.tune_base else None, a.groups,
             a.tune_column)
    print(f"\nrun time {time.perf_counter() - t_start:.0f} s (--jobs {a.jobs})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

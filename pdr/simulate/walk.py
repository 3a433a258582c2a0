"""The walking simulator itself: :func:`simulate_walk` (the package docstring, :mod:`pdr.simulate`, says what it models)."""

from __future__ import annotations

import datetime as _dt
from typing import TYPE_CHECKING, Any

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.simulate.config import (
    DEFAULT_PLACE,
    MAX_SAMPLES,
    MU0_4PI,
    SimConfig,
    samples_limit_text,
)
from pdr.simulate.motion import (
    STAND,
    Carry,
    Timeline,
    body_state,
    build_timeline,
    dedupe,
    make_carry,
    random_route,
    to_device,
)
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL, PRESSURE, GroundTruth, SensorStream, Trace, TraceMetadata

if TYPE_CHECKING:
    from pdr.floorplan import FloorPlan

__all__ = ["simulate_walk", "from_timeline", "wall_corners", "clear_of_walls"]


# ----------------------------------------------------------------------------------------------
# magnetic environment


def _dipoles(
    fp: FloorPlan | None, cfg: SimConfig, field_enu: np.ndarray, mn: float, rng: np.random.Generator
):
    """Dipole positions (map metres, (D, 2)) and moments (ENU, (D, 3), A·m²)."""
    xy = []
    if fp is not None:
        xy = [(c.x_m, c.y_m) for c in fp.columns if c.steel]
        if cfg.anomalies and len(fp.walls):
            seg = fp.walls
            ln = np.hypot(*(seg[:, 1] - seg[:, 0]).T)
            pick = rng.choice(len(seg), size=cfg.anomalies, p=ln / ln.sum())
            f = rng.uniform(0.0, 1.0, cfg.anomalies)[:, None]
            xy += list(map(tuple, seg[pick, 0] + f * (seg[pick, 1] - seg[pick, 0])))
    elif cfg.anomalies and cfg.route is not None:
        r = np.asarray(cfg.route, dtype=float)
        base = r[rng.integers(0, len(r), cfg.anomalies)]
        ang = rng.uniform(0, 2 * np.pi, cfg.anomalies)
        xy = list(map(tuple, base + 1.5 * np.column_stack([np.cos(ang), np.sin(ang)])))
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    n = len(xy)
    bhat = field_enu / np.linalg.norm(field_enu)
    m = cfg.anomaly_moment_am2 * (rng.uniform(0.5, 1.5, n)[:, None] * bhat + rng.normal(0.0, 0.5, (n, 3)))
    return xy, m


def _map_to_enu(dx: np.ndarray, dy: np.ndarray, mn: float) -> tuple[np.ndarray, np.ndarray]:
    """Map-frame displacement -> (east, north): map +y has true azimuth mn (rad)."""
    return dx * np.cos(mn) + dy * np.sin(mn), -dx * np.sin(mn) + dy * np.cos(mn)


def _field_enu(
    x: np.ndarray, y: np.ndarray, z_m: float, earth: np.ndarray, dip_xy, dip_m, mn: float
) -> np.ndarray:
    """Earth field + dipoles at map points, ENU µT, (N, 3).

    Each dipole acts within 12 m (beyond, it adds < 0.01 µT); the phone's samples near it are
    found with a k-d tree, so the cost grows with the samples near dipoles, not samples × dipoles.
    """
    b = np.tile(earth, (len(x), 1))
    if not len(dip_xy) or not len(x):
        return b
    from scipy.spatial import cKDTree

    soft = 0.5  # m: column radius, keeps the field finite beside it
    tree = cKDTree(np.column_stack([x, y]))
    for (px, py), m, idx in zip(dip_xy, dip_m, tree.query_ball_point(dip_xy, r=12.0), strict=True):
        if not idx:
            continue
        idx = np.sort(np.asarray(idx))
        e, n = _map_to_enu(x[idx] - px, y[idx] - py, mn)
        r = np.column_stack([e, n, np.full(len(idx), z_m - 1.0)])
        r2 = (r * r).sum(axis=1) + soft * soft
        rhat = r / np.sqrt(r2)[:, None]
        b[idx] += MU0_4PI * (3.0 * (rhat @ m)[:, None] * rhat - m) / r2[:, None] ** 1.5
    return b


# ----------------------------------------------------------------------------------------------
# the simulator


def _sample_times(n: int, rate_hz: float, jitter_s: float, rng: np.random.Generator) -> np.ndarray:
    # always draw, so that a noiseless and a noisy config with the same seed share every other draw
    j = np.clip(rng.normal(0.0, 1.0, n) * jitter_s, -0.4 / rate_hz, 0.4 / rate_hz)
    return np.arange(n) / rate_hz + j


def _os_bias(t: np.ndarray, h: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The OS's hard-iron estimate: piecewise constant, converging on h at each update."""
    end = float(t[-1]) if len(t) else 0.0
    upd = [rng.uniform(3.0, 10.0)]
    while upd[-1] < end:
        upd.append(upd[-1] + rng.uniform(15.0, 45.0))
    err = [rng.normal(0.0, 20.0, 3)]
    for _ in upd:
        err.append(0.25 * err[-1] + rng.normal(0.0, 1.0, 3))
    est = h + np.asarray(err)
    return est[np.searchsorted(np.asarray(upd), t, side="right")]


def simulate_walk(
    floorplan: FloorPlan | None, config: SimConfig | None = None, *, map_file: str | None = None
) -> Trace:
    """Simulate a walk on a floor plan: sensor streams and dense ground truth.

    Parameters
    ----------
    floorplan : FloorPlan or None
        The plan walked on (map metres, ``map_north_deg``, steel columns); None = open
        space (then ``config.route`` is required and ``map_north_deg`` is 0).
    config : SimConfig, optional
        Every option; default ``SimConfig()`` (a random two-minute walk, phone in the hand).
    map_file : str, optional
        The plan's file, recorded as ``metadata.extra["map_file"]`` (relative to
        :func:`pdr.resources.maps_dir` when it lies there) so that tools find the map again.

    Returns
    -------
    Trace
        Streams ``accelerometer`` (m/s², specific force), ``gyroscope`` (rad/s),
        ``magnetometer_uncalibrated`` (µT, raw; ``bias`` = the OS estimate when
        ``os_calibration``) and ``magnetometer`` (µT, raw − OS bias) on jittered clocks
        starting at 0 s; truth on a uniform grid: ``x_m, y_m`` (map metres), series
        ``heading_true_deg`` / ``heading_magnetic_deg`` (device heading: azimuth of device
        +y), ``walk_heading_true_deg`` (walking direction; the body's facing while standing),
        ``qw, qx, qy, qz`` (device -> ENU), events ``step_t_s`` (heel strike ending each
        step) and ``stride_m`` (distance of that step). ``metadata.extra`` holds the true
        hard iron ``hard_iron_ut``, the recovering ``soft_iron`` S, the field and the config.

    Raises
    ------
    ConfigError
        A route point outside the walkable area or a route leg crossing a wall; a walk of more
        than :data:`~pdr.simulate.config.MAX_SAMPLES` samples per stream (its length × the higher
        of ``rate_hz`` and ``truth_rate_hz``), refused before it is built.

    Examples
    --------
    >>> tr = simulate_walk(None, SimConfig(route=((0, 0), (20, 0)), rate_hz=50, seed=1))
    >>> sorted(tr.sensors)
    ['accelerometer', 'gyroscope', 'magnetometer', 'magnetometer_uncalibrated']
    >>> int(tr.truth.events["step_t_s"].size)
    29
    """
    cfg = config or SimConfig()
    ss = np.random.SeedSequence(cfg.seed)
    seeds = ss.spawn(8)
    r_route, r_gait, r_carry, r_mag, r_acc, r_gyro, r_magn, r_os = (np.random.default_rng(s) for s in seeds)
    if cfg.route is not None:
        route = dedupe(np.asarray(cfg.route, dtype=float))
        if len(route) < 2:
            raise ConfigError("simulate: --route: expected at least two distinct points")
        if floorplan is not None:
            where = floorplan.source or floorplan.name or "map"
            inside = floorplan.contains_xy(route[:, 0], route[:, 1])
            if not inside.all():
                p = route[np.argmin(inside)]
                raise ConfigError(f"{where}: route point ({p[0]:g}, {p[1]:g}) m is outside the walkable area")
            hit = floorplan.crossings(route)
            if hit.any():
                j = int(np.argmax(hit))
                raise ConfigError(
                    f"{where}: route leg {j} ({route[j][0]:g}, {route[j][1]:g}) -> "
                    f"({route[j + 1][0]:g}, {route[j + 1][1]:g}) m crosses a wall"
                )
    else:
        if floorplan is None:
            raise ConfigError("simulate: expected a floor plan or a --route, found neither")
        speed = cfg.step_hz * cfg.stride_m
        walk_s = max(
            cfg.duration_s - cfg.stops * cfg.stop_s - 360.0 * cfg.turn_in_place / cfg.turn_rate_dps
            - cfg.calibration_motion_s - 2.0, 3.0
        )
        route = random_route(floorplan, 0.92 * walk_s * speed, r_route, clearance_m=0.5)

    tl = build_timeline(route, cfg, r_gait)
    end = tl.end_s
    rate = max(cfg.rate_hz, cfg.truth_rate_hz or 0.0)
    if end * rate > MAX_SAMPLES:  # checked before any per-sample array is built
        raise ConfigError(
            f"simulate: the walk lasts {end:,.0f} s (route, pauses, turns and calibration motion): "
            f"{end * rate:,.0f} samples per stream at {rate:g} Hz, over the limit: expected {samples_limit_text()}; "
            f"shorten the route, the pauses or lower --rate-hz / --truth-rate-hz")
    if floorplan is not None:  # a rounded corner that touches a wall is cut less, until none does
        tl = clear_of_walls(floorplan, route, tl,
                            lambda cuts: build_timeline(route, cfg, np.random.default_rng(seeds[1]), cuts))
    return from_timeline(floorplan, cfg, tl, route, map_file, (r_carry, r_mag, r_acc, r_gyro, r_magn, r_os))


def from_timeline(
    floorplan: FloorPlan | None, cfg: SimConfig, tl: Timeline, route: np.ndarray, map_file: str | None,
    rngs: tuple, levels: Any = None,
) -> Trace:
    """Sensors, truth and metadata of a walk whose timeline is built (``levels``: a walk over several levels, a :class:`pdr.simulate.levels.LevelTruth`)."""
    from pdr.geomag import earth_field

    r_carry, r_mag, r_acc, r_gyro, r_magn, r_os = rngs
    mn_deg = float(floorplan.map_north_deg) if floorplan is not None else 0.0
    mn = np.radians(mn_deg)
    end = tl.end_s
    carry = make_carry(cfg, end, r_carry)
    lat, lon = cfg.lat_deg, cfg.lon_deg
    if lat is None or lon is None:
        if floorplan is not None and floorplan.georeferenced:
            lat, lon = floorplan.origin_lat_deg, floorplan.origin_lon_deg
        else:
            lat, lon = DEFAULT_PLACE
    start = _dt.datetime.fromisoformat(cfg.start_utc).astimezone(_dt.timezone.utc)
    try:
        ef = earth_field(float(lat), float(lon), start)
    except TraceError as e:
        raise ConfigError(f"simulate: --start-utc {cfg.start_utc} at ({float(lat):g}, {float(lon):g}): {e}") from None
    earth = ef.enu_ut
    dip_xy, dip_m = _dipoles(floorplan, cfg, earth, mn, r_mag)
    h = (
        np.asarray(cfg.hard_iron_ut, dtype=float)
        if cfg.hard_iron_ut is not None
        else r_mag.uniform(-60, 60, 3)
    )
    if cfg.soft_iron is not None:
        W = np.asarray(cfg.soft_iron, dtype=float)
    else:
        A = r_mag.normal(0.0, 0.03, (3, 3))
        W = np.eye(3) + (A + A.T) / 2 + np.diag(r_mag.uniform(-0.06, 0.06, 3))
    z_phone = {"hand": 1.2, "pocket": 0.85, "swing": 0.8}[cfg.carry]

    n = int(np.floor(end * cfg.rate_hz))
    sensors: dict[str, SensorStream] = {}

    def rnd(v: np.ndarray, decimals: int) -> np.ndarray:
        return np.round(v, decimals) if cfg.round_output else v

    # accelerometer: specific force, scale, bias, noise
    t = rnd(_sample_times(n, cfg.rate_hz, cfg.jitter_s, r_acc), 6)
    st = body_state(tl, carry, cfg, mn, t)
    f = to_device(st.R, st.f_enu)
    acc_scale = r_acc.standard_normal(3) * cfg.acc_scale
    acc_bias = r_acc.standard_normal(3) * cfg.acc_bias_mps2
    acc = f * (1.0 + acc_scale) + acc_bias
    sensors[ACC] = SensorStream(ACC, t, rnd(acc + r_acc.standard_normal((n, 3)) * cfg.acc_noise_mps2, 3))
    # gyroscope (same IMU chip and clock as the accelerometer): scale, bias + random-walk drift, noise
    gyro_scale = r_gyro.standard_normal(3) * cfg.gyro_scale
    gyro_bias = r_gyro.standard_normal(3) * cfg.gyro_bias_radps
    drift = np.cumsum(r_gyro.standard_normal((n, 3)), axis=0) * (cfg.gyro_drift_radps / np.sqrt(cfg.rate_hz))
    gyro = st.omega * (1.0 + gyro_scale) + gyro_bias + drift
    sensors[GYRO] = SensorStream(
        GYRO, t, rnd(gyro + r_gyro.standard_normal((n, 3)) * cfg.gyro_noise_radps, 4)
    )
    # magnetometer: (earth + dipoles) in the device frame, soft and hard iron, noise
    t = rnd(_sample_times(n, cfg.rate_hz, cfg.jitter_s, r_magn), 6)
    st = body_state(tl, carry, cfg, mn, t)
    # the field is smooth along the path (cm between samples): dipoles at ≤ 25 Hz, interpolated in time
    k = max(1, int(cfg.rate_hz // 25))
    sub = np.unique(np.r_[np.arange(0, n, k), n - 1]) if n else np.arange(0)
    b_sub = _field_enu(st.x[sub], st.y[sub], z_phone, earth, dip_xy, dip_m, mn)
    b_enu = np.column_stack([np.interp(t, t[sub], b_sub[:, j]) for j in range(3)]) if n else b_sub
    b_dev = to_device(st.R, b_enu)
    raw = b_dev @ W.T + h + r_magn.standard_normal((n, 3)) * cfg.mag_noise_ut
    if cfg.os_calibration:
        raw, bias = rnd(raw, 2), rnd(_os_bias(t, h, r_os), 2)
        sensors[MAG_UNCAL] = SensorStream(MAG_UNCAL, t, raw, bias=bias)
        sensors[MAG] = SensorStream(MAG, t, rnd(raw - bias, 2))
    else:
        sensors[MAG_UNCAL] = SensorStream(MAG_UNCAL, t, rnd(raw, 2))

    if levels is not None:
        sensors[PRESSURE] = levels.pressure_stream(tl, carry, cfg, mn, end)
    truth = _truth(tl, carry, cfg, mn, end, ef.declination_deg, levels)
    plan_file = map_file if map_file is not None else (floorplan.source if floorplan else "")
    meta = TraceMetadata(
        source_format="simulated", device=f"pdr.simulate ({cfg.carry})", start_utc=start, lat_deg=float(lat),
        lon_deg=float(lon), alt_m=0.0, site=floorplan.name if floorplan is not None else "",
        floor_name=(floorplan.level or "") if floorplan is not None else "",
        extra={
            "simulator_config": cfg.to_json(), "seed": cfg.seed, "carry": cfg.carry, "map_north_deg": mn_deg,
            "hard_iron_ut": [round(float(v), 12) for v in h], "soft_iron": np.linalg.inv(W).tolist(),
            "soft_iron_distortion": W.tolist(), "declination_deg": ef.declination_deg,
            "inclination_deg": ef.inclination_deg, "field_ut": ef.total_ut, "field_model": ef.model,
            "anomalies_xy_m": dip_xy.tolist(), "route_xy_m": route.tolist(),
            "distance_m": float(tl.length.sum()),
            "map_file": _map_name(plan_file),
            **embedded_plan(plan_file),
            "level_id": (getattr(floorplan, "level_id", None) or "") if floorplan is not None else "",
            "acc_bias_mps2": acc_bias.tolist(),
            "acc_scale": acc_scale.tolist(),
            "gyro_bias_radps": gyro_bias.tolist(),
            "gyro_scale": gyro_scale.tolist(),
        },
    )  # fmt: skip
    if levels is not None:
        meta = levels.metadata(meta)
    return Trace(sensors=sensors, metadata=meta, truth=truth)


def _truth(
    tl: Timeline, carry: Carry, cfg: SimConfig, mn: float, end: float, decl_deg: float,
    levels: Any = None,
) -> GroundTruth:
    rate = cfg.truth_rate_hz or cfg.rate_hz
    t = np.arange(int(np.floor(end * rate))) / rate
    st = body_state(tl, carry, cfg, mn, t)
    heading = np.mod(np.degrees(np.arctan2(st.R[:, 0, 1], st.R[:, 1, 1])), 360.0)  # azimuth of device +y
    q = st.quat
    steps = tl.kind != STAND
    series = {
        "heading_true_deg": heading, "heading_magnetic_deg": np.mod(heading - decl_deg, 360.0),
        "walk_heading_true_deg": np.mod(np.degrees(st.walk_az), 360.0),
        "qw": q[:, 0], "qx": q[:, 1], "qy": q[:, 2], "qz": q[:, 3],
    }  # fmt: skip
    floor = None
    if levels is not None:
        series["height_m"] = st.z
        floor = levels.floor_of_height(st.z)
    return GroundTruth(
        t_s=t, x_m=st.x, y_m=st.y, floor=floor, series=series,
        events={"step_t_s": (tl.t0 + tl.dur)[steps], "stride_m": tl.length[steps]},
    )  # fmt: skip


def clear_of_walls(floorplan: FloorPlan, route: np.ndarray, tl: Timeline, build) -> Timeline:  # noqa: ANN001
    """``tl`` with each rounded corner that touches a wall cut less (halved, up to 12 times): ``build(cuts)`` rebuilds it."""
    cuts = np.full(len(route), 0.4)
    for _ in range(12):
        near = wall_corners(floorplan, tl, route)
        if near is None:
            break
        cuts[near] = np.where(cuts[near] > 0.01, cuts[near] / 2.0, 0.0)
        tl = build(cuts)
    return tl


def wall_corners(fp: FloorPlan, tl: Timeline, route: np.ndarray) -> np.ndarray | None:
    """Route vertices whose rounded corner crosses a wall (path checked every 5 cm), or None."""
    total = float(tl.length.sum())
    g = np.r_[np.arange(0.0, total, 0.05), total]
    x, y, _, _ = tl.path.at(g)
    hit = np.nonzero(fp.crossings(np.column_stack([x, y])))[0]
    if not hit.size:
        return None
    d = np.hypot(route[None, :, 0] - x[hit, None], route[None, :, 1] - y[hit, None])
    return np.unique(np.argmin(d, axis=1))


#: Largest plan a simulated walk carries inside its file (``map_geojson``), bytes
MAX_EMBEDDED_PLAN_BYTES = 4_000_000


def embedded_plan(path: str) -> dict[str, str]:
    """``{"map_geojson": text, "map_sha256": hex}`` of a one-file GeoJSON plan, for the walk to carry its plan.

    Empty for no plan, an IMDF folder or zip, or a file over :data:`MAX_EMBEDDED_PLAN_BYTES`
    (the walk then names its plan only, and a command without ``--map`` says so).
    """
    import hashlib
    import zipfile
    from pathlib import Path

    if not path or not Path(path).is_file() or zipfile.is_zipfile(path):
        return {}
    from pdr.floorplan.untrusted import read_regular

    if Path(path).stat().st_size > MAX_EMBEDDED_PLAN_BYTES:
        return {}
    data = read_regular(Path(path), str(path))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return {}
    return {"map_geojson": text, "map_sha256": hashlib.sha256(data).hexdigest()}


def _map_name(path: str) -> str:
    """A plan's name in the shipped maps folder when it lies there, else its absolute path.

    Only a shipped plan is found again from a trace (:func:`pdr.pipeline.run.resolve_map`); another
    plan's absolute path is kept for the user to read, and comes back with ``--map``.
    """
    from pathlib import Path

    from pdr.resources import maps_dir

    if not path:
        return ""
    try:
        return Path(path).resolve().relative_to(maps_dir().resolve()).as_posix()
    except (ValueError, OSError):
        try:
            return str(Path(path).resolve())
        except OSError:
            return str(path)


"""The rotation vector as an input (issue 22, item 3): ``os-fused`` keeps its turns and learns its north."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.errors import TraceError
from pdr.frames import angle_diff_deg
from pdr.heading.os_fused import windowed_circular_mean_rad
from pdr.heading.sources import OSFusedSource
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.sensor_stream import SensorStream
from pdr.trace import ROTATION_VECTOR


def _brute_mean(t, a, w, window_s):
    out = np.empty_like(a)
    for i, ti in enumerate(t):
        sel = np.abs(t - ti) <= 0.5 * window_s
        z = np.sum(w[sel] * np.exp(1j * a[sel]))
        out[i] = a[i] if abs(z) <= 1e-12 else np.angle(z)
    return out


def test_the_windowed_mean_is_the_circular_mean_of_each_window():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.005, 0.03, 400))
    a = np.angle(np.exp(1j * (math.pi + rng.normal(0.0, 0.3, t.size))))  # around ±180°: wraps
    w = rng.uniform(0.0, 2.0, t.size)
    got = windowed_circular_mean_rad(t, a, w, 0.7)
    np.testing.assert_allclose(np.angle(np.exp(1j * (got - _brute_mean(t, a, w, 0.7)))), 0.0, atol=1e-9)
    whole = windowed_circular_mean_rad(t, a, w, math.inf)
    assert np.allclose(whole, np.angle(np.sum(w * np.exp(1j * a))))
    none = windowed_circular_mean_rad(t, a, np.zeros_like(a), 0.7)  # no weight anywhere: the angle itself
    np.testing.assert_array_equal(none, a)


@pytest.fixture(scope="module")
def walk_with_rotation_vector():
    """A simulated walk plus a rotation vector: the true attitude turned by a yaw error of 25° + 0.1°/s."""
    from pdr.floorplan import load_floorplan
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig, simulate_walk

    tr = simulate_walk(load_floorplan(maps_dir() / "hall.geojson"), SimConfig(seed=4, duration_s=150))
    g = tr.truth
    q_true = Rotation.from_quat(np.column_stack([g.series[k] for k in ("qx", "qy", "qz", "qw")]))  # device -> ENU
    err_deg = 25.0 + 0.1 * (g.t_s - g.t_s[0])
    q_rv = Rotation.from_euler("z", -err_deg[:, None], degrees=True) * q_true  # a turn about up: the azimuth + err
    xyzw = q_rv.as_quat()
    sensors = dict(tr.sensors)
    sensors[ROTATION_VECTOR] = SensorStream(name=ROTATION_VECTOR, t_s=g.t_s, values=xyzw)
    return dataclasses.replace(tr, sensors=sensors), err_deg


def test_os_fused_keeps_the_rotation_vectors_turns_and_takes_the_fused_north(walk_with_rotation_vector):
    tr, err_deg = walk_with_rotation_vector
    cfg = dict(declination=None)
    fused = run_pipeline(tr, PipelineConfig(heading_source="fusion", **cfg))
    rv = run_pipeline(tr, PipelineConfig(heading_source="os", **cfg))
    both = run_pipeline(tr, PipelineConfig(heading_source="os-fused", **cfg))
    off_rv = angle_diff_deg(rv.heading_deg, fused.heading_deg)
    off_both = angle_diff_deg(both.heading_deg, fused.heading_deg)
    # the rotation vector is off by its error (true north, 25° growing by 15°); os-fused is on the fused north
    t = np.asarray(rv.t_s)
    late, early = t > t[0] + 0.8 * (t[-1] - t[0]), t < t[0] + 0.2 * (t[-1] - t[0])
    assert np.median(off_rv[late]) - np.median(off_rv[early]) > 8.0  # the drift
    assert np.median(np.abs(off_rv)) > 5.0
    assert np.median(np.abs(off_both)) < 2.0
    # ... with the rotation vector's turns: what it adds to the rotation vector changes slowly
    added = np.unwrap(np.radians(angle_diff_deg(both.heading_deg, rv.heading_deg)))
    step_dt = np.diff(np.asarray(both.t_s))
    assert np.percentile(np.abs(np.degrees(np.diff(added))) / np.maximum(step_dt, 1e-3), 95) < 3.0  # deg/s
    assert both.heading_reference == fused.heading_reference


def test_os_fused_needs_a_rotation_vector(walk_with_rotation_vector):
    tr, _ = walk_with_rotation_vector
    sensors = {k: v for k, v in tr.sensors.items() if k != ROTATION_VECTOR}
    with pytest.raises(TraceError, match="rotation_vector"):
        run_pipeline(dataclasses.replace(tr, sensors=sensors), PipelineConfig(heading_source="os-fused"))
    with pytest.raises(Exception, match="window"):
        OSFusedSource(window_s=0.0)

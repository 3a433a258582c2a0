"""Extension points: heading sources and positioners are registries the pipeline and the CLI read."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pdr.cli import build_parser
from pdr.errors import ConfigError
from pdr.frames import angle_diff_deg
from pdr.heading.sources import HEADING_SOURCES, HeadingContext, HeadingTrack, register_heading_source
from pdr.io import read_trace
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.position import POSITIONERS, DeadReckoning, Positions, StepInput, register_positioner
from pdr.resources import traces_dir


@pytest.fixture(scope="module")
def walk():
    return read_trace(traces_dir() / "hall_hand.pdr.zip")


def test_registries_and_cli_choices():
    assert {"fusion", "compass", "gyro", "os"} <= set(HEADING_SOURCES)
    assert "dead-reckoning" in POSITIONERS
    p = build_parser()
    args = p.parse_args(["track", "x.pdr.zip", "--heading", "os"])
    assert args.heading == "os"
    with pytest.raises(ConfigError, match="heading_source"):
        PipelineConfig(heading_source="nope")


class _Constant:
    """A user's own heading source: due grid-east, whatever the sensors say."""

    name = "constant-east"
    needs = ()

    def heading(self, ctx: HeadingContext) -> HeadingTrack:
        return HeadingTrack(t_s=ctx.t_s, heading_rad=np.full(ctx.t_s.size, math.pi / 2), reference="grid",
                            source=self.name)


def test_a_users_heading_source_and_positioner_plug_in(walk):
    register_heading_source(_Constant())
    try:
        res = run_pipeline(walk, PipelineConfig(heading_source="constant-east"))
        assert res.heading_reference == "grid" and np.allclose(res.heading_deg, 90.0)
        # every step east (a bout's first, the push-off, counts no length: pdr.motion.stride.gait_start_factor)
        moved = np.diff(res.x_m)
        assert np.allclose(np.diff(res.y_m), 0.0) and np.all(moved[res.stride_m[1:] > 0] > 0) and moved.sum() > 50
    finally:
        HEADING_SOURCES.pop("constant-east")

    class Doubler:
        name = "doubler"

        def position(self, steps: StepInput) -> Positions:
            p = DeadReckoning().position(StepInput(steps.t_s, steps.heading_rad, 2 * steps.stride_m,
                                                   steps.start_xy_m, steps.start_t_s))
            return Positions(p.x_m, p.y_m)

    register_positioner(Doubler())
    try:
        a = run_pipeline(walk, PipelineConfig())
        b = run_pipeline(walk, PipelineConfig(positioner="doubler"))
        sx, sy = a.start_xy_m
        assert np.allclose(b.x_m - sx, 2 * (a.x_m - sx)) and np.allclose(b.y_m - sy, 2 * (a.y_m - sy))
    finally:
        POSITIONERS.pop("doubler")
    with pytest.raises(ConfigError, match="positioner"):
        register_positioner(object())


def test_dead_reckoning_uncertainty_grows_with_heading_accuracy():
    n = 100
    steps = StepInput(t_s=np.arange(n) * 0.5, heading_rad=np.zeros(n), stride_m=np.full(n, 0.7),
                      start_xy_m=(0.0, 0.0), start_t_s=0.0, heading_sigma_deg=np.full(n, 5.0))
    p = DeadReckoning().position(steps)
    assert np.all(np.diff(p.sigma_m) > 0)
    # after 70 m at 5° of lasting heading error: about 70 m × 0.087 = 6.1 m across the track
    assert p.sigma_m[-1] == pytest.approx(math.hypot(70 * math.radians(5.0), 0.05 * 0.7 * math.sqrt(n)), rel=1e-9)


def test_pipeline_track_carries_position_uncertainty(walk):
    res = run_pipeline(walk, PipelineConfig())
    assert res.position_sigma_m is not None and res.position_sigma_m.shape == res.x_m.shape
    assert np.all(np.isfinite(res.position_sigma_m)) and res.position_sigma_m[-1] > res.position_sigma_m[0]


def test_the_os_rotation_vector_source_on_a_real_walk(shared_data):
    path = sorted((shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))[3]
    tr = read_trace(path)
    os_ = run_pipeline(tr, PipelineConfig(heading_source="os", declination=None))
    comp = run_pipeline(tr, PipelineConfig(heading_source="compass", declination=None))
    assert os_.heading_reference == comp.heading_reference
    # Android's own fused azimuth and our tilt-compensated compass agree on a phone held flat
    assert abs(float(np.median(angle_diff_deg(os_.heading_deg, comp.heading_deg)))) < 10.0


def test_registries_are_filled_explicitly_on_first_use():
    """Importing a module registers nothing; the built-ins come from each stage's register_defaults."""
    import subprocess
    import sys

    code = ("import pdr.position.mapmatch, pdr.heading.sources as s, pdr.position as p\n"
            "assert dict.__len__(p.POSITIONERS) == 0 and dict.__len__(s.HEADING_SOURCES) == 0\n"
            "assert list(p.POSITIONERS) == ['dead-reckoning', 'map-match']\n"
            "assert list(s.HEADING_SOURCES) == ['fusion', 'compass', 'gyro', 'os', 'os-fused']\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr

"""The stages against simulated truth (exact answers): calibration, steps, heading, path.

End-to-end checks of the simulator with the project's stages: what the
simulator knows exactly (h and S, heel-strike times, heading, positions) is
what the stages must find.
"""

from __future__ import annotations

import numpy as np
import pytest

from pdr import frames
from pdr.simulate import SimConfig, simulate_walk
from pdr.trace import ACC, GYRO, MAG_UNCAL

W_2D = ((1.08, 0.05, 0.0), (0.05, 0.94, 0.0), (0.0, 0.0, 1.0))  # in-plane soft iron (phone flat)
H = (30.0, -45.0, 60.0)


@pytest.fixture(scope="module")
def turn_then_walk():
    cfg = SimConfig(route=((0, 0), (25, 0), (25, 15)), seed=2, rate_hz=50, turn_in_place=2, pitch_deg=0.0,
                    hard_iron_ut=H, soft_iron=W_2D, os_calibration=False, stops=0)  # fmt: skip
    return simulate_walk(None, cfg)


def test_turn_in_place_calibration_recovers_the_compass(turn_then_walk):
    """The paper's procedure on simulated raw data: the calibrated compass gives the true magnetic heading."""
    from pdr.calibration.from_trace import fit_method

    tr = turn_then_walk
    res = fit_method(tr, "auto")  # found: the turn in place, a flat turn -> the horizontal ellipse
    assert res.status == "accepted" and res.window.kind == "flat-turn" and res.calibration.method == "conic2d"
    assert res.window.turned_deg > 650
    cal = res.calibration
    # 2-D model: the horizontal centre = h_xy, the horizontal matrix ∝ W_xy⁻¹
    centre = np.asarray(cal.hard_iron_ut[:2]) + np.asarray(getattr(cal, "horizontal_center_ut", np.zeros(2)))
    np.testing.assert_allclose(centre, H[:2], atol=0.5)
    hm = np.asarray(cal.horizontal_matrix)
    inv = np.linalg.inv(np.asarray(W_2D)[:2, :2])
    np.testing.assert_allclose(hm / np.sqrt(np.linalg.det(hm)), inv / np.sqrt(np.linalg.det(inv)), atol=0.01)
    mag = tr[MAG_UNCAL]
    acc = tr[ACC].interp(mag.t_s)
    still = mag.t_s < 1.5 + 720 / 45.0  # standing and turning: acc is the gravity direction
    h = np.degrees(cal.heading_rad(mag.values[still], acc[still]))
    truth = np.interp(
        mag.t_s[still], tr.truth.t_s, np.unwrap(tr.truth.series["heading_magnetic_deg"], period=360)
    )
    err = frames.angle_diff_deg(h, truth)
    assert np.sqrt(np.mean(err**2)) < 1.5  # field noise 0.4 µT of ~30 µT horizontal, bias, sway
    S = np.asarray(tr.metadata.extra["soft_iron"])  # the true model gives the truth too (the reference)
    exact = np.degrees(frames.device_heading_rad(acc[still], (mag.values[still] - np.asarray(H)) @ S.T))
    assert np.sqrt(np.mean(frames.angle_diff_deg(exact, truth) ** 2)) < 1.5


def test_steps_are_found_within_a_tenth_of_a_second():
    from pdr.motion.steps import detect_steps

    for carry in ("hand", "pocket", "swing"):
        tr = simulate_walk(
            None, SimConfig(route=((0, 0), (40, 0), (40, 20)), seed=5, rate_hz=100, carry=carry)
        )
        a = tr[ACC]
        found = detect_steps(a.t_s, a.values, None, tr[GYRO].interp(a.t_s)).t_s
        true = tr.truth.events["step_t_s"]
        near = np.abs(found[:, None] - true[None, :]).min(axis=0)
        assert np.mean(near <= 0.1) >= 0.95, carry
        assert abs(len(found) - len(true)) <= max(2, 0.03 * len(true)), carry


def test_heading_and_path_error_against_the_truth():
    from pdr.floorplan import load_floorplan
    from pdr.pipeline.evaluate import evaluate
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.resources import maps_dir

    fp = load_floorplan(maps_dir() / "office.geojson")
    tr = simulate_walk(fp, SimConfig(seed=7, duration_s=90, rate_hz=50))
    res = run_pipeline(tr, PipelineConfig(), fp)
    row = evaluate([tr], [res], [fp]).rows[0].to_dict()
    assert row["heading_rms_deg"] < 8.0
    assert row["mean_m"] < 0.05 * tr.metadata.extra["distance_m"]


def test_a_u_turn_turns_clockwise_on_every_machine():
    """A route that doubles back gives ±π to the last place of the machine's arctan2: it is +π, always."""
    from pdr.simulate.path import turn_rad

    pi = np.pi
    ties = np.array([pi, -pi, pi - 1e-12, -pi + 1e-12, 3 * pi, -3 * pi, np.nextafter(pi, 0.0)])
    assert np.all(turn_rad(ties) == pi)
    kept = np.array([0.0, 1e-17, -1e-14, 0.5, -2.9, pi - 1e-6, -(pi - 1e-6)])
    assert np.array_equal(turn_rad(kept), kept)  # a turn within ±π is itself, to the bit
    wrapped = turn_rad(np.array([2 * pi + 0.1, -2 * pi - 0.1, 4.0, -4.0]))
    assert np.allclose(wrapped, [0.1, -0.1, 4.0 - 2 * pi, 2 * pi - 4.0], atol=1e-12)
    # the azimuths of a route out and back: the walker turns clockwise at the end, as the pieces say
    from pdr.simulate.path import leg_pieces

    xy = np.array([[0.0, 0.0], [0.0, 10.0], [0.0, 0.0]])
    _, first, last = leg_pieces(xy, 0.0, 0.5)
    assert first == pytest.approx(0.0) and last == pytest.approx(pi)

"""A walking simulator with dense ground truth: :func:`simulate_walk`.

A route on a floor plan (given points, or a random walk through the walkable
area that never crosses a wall) is walked with a gait model, the phone is
carried in the hand, a trouser pocket or a swinging hand, and its sensors are
sampled with the errors of a phone. Every quantity is an analytic function
of time, evaluated vectorized at each sensor's jittered sample times.

Conventions (DESIGN.md): Android device frame (x right of the screen, y top,
z out of the screen); accelerometer = specific force (flat, screen up:
+9.81 m/s² on z); gyroscope rad/s about the device axes; world ENU; truth
quaternions device -> ENU, scalar first; map frame metres with
``map heading = true heading − map_north_deg``.

Model
-----
- Path: the route's polyline with rounded corners (pieces of constant
  curvature following a sin² profile, starting where a circle of radius
  ``turn_radius_m`` would, cutting the vertex by ≤ 0.4 m and less where that
  would touch a wall); corners sharper than ``pivot_deg``, pauses and the
  optional turn in place are walked as standing intervals in which the body
  turns (smooth-step yaw). Distance along the path in step k (duration
  T_k, stride s_k, u = (t − t_k)/T_k in [0, 1)) is
  ``D_k + s_k (u + a sin(2πu)/(2π))``: fastest at heel strike, slowest at
  mid-stance (inverted pendulum); the first and last step of each walk
  start from / end at rest.
- Vertical bounce ``z = A ((1 − cos 2πu) + q (1 − cos 4πu)) / 2`` (lowest at
  heel strike = the step event, where the vertical acceleration peaks),
  a heel-strike jolt (damped 12 Hz, in vertical acceleration and attitude),
  lateral sway at half the step frequency. Step frequency and stride vary
  from step to step (AR(1), coefficient of variation ``step_hz_cv``,
  ``stride_cv``).
- Attitude = ``Rz(−yaw) Rx(pitch) Ry(roll)`` (scipy ``"ZXY"`` intrinsic)
  from body frame (x right, y forward, z up) angles: hand = chosen pitch and
  roll plus smooth random sway and band-limited tremor; pocket = device y up the thigh (pitch 90°)
  swinging with the leg; swing = device x up, y forward, swinging with the
  arm. The gyroscope truth is the analytic body rate of those angles.
- Magnetometer: WMM field at the place and date (:func:`pdr.geomag.earth_field`)
  + point dipoles (steel columns of the plan and ``anomalies`` random ones
  on its walls; field ∝ 1/r³) + the phone's soft and hard iron,
  ``m_raw = W b_device + h + noise``; the recovering calibration is
  ``S = W⁻¹`` with ``m = S (m_raw − h)`` (DESIGN.md's model). The
  OS-calibrated stream subtracts a piecewise-constant, converging estimate
  of ``h`` (``MAG_UNCAL.bias``).
- Clocks: accelerometer and gyroscope share one jittered clock (one IMU chip),
  the magnetometer has its own; the truth is on a uniform grid from 0 s.

Modules: :mod:`pdr.simulate.config` (:class:`SimConfig`), :mod:`pdr.simulate.motion`
(route, path, timeline, body motion and attitude); this module adds the sensors.
"""

from __future__ import annotations

__all__ = ["SimConfig", "simulate_walk", "LevelWalk", "simulate_levels_walk", "CARRIES", "GRAVITY_MPS2", "MU0_4PI"]

from pdr.lazy import lazy_exports

# the public names, loaded on first use (PEP 562): ``pdr simulate``'s parser reads its limits from
# pdr.simulate.config without loading the simulator (and shapely) into every command
_LAZY = {
    "SimConfig": "pdr.simulate.config",
    "CARRIES": "pdr.simulate.config",
    "GRAVITY_MPS2": "pdr.simulate.config",
    "MU0_4PI": "pdr.simulate.config",
    "simulate_walk": "pdr.simulate.walk",
    "LevelWalk": "pdr.simulate.levels",
    "simulate_levels_walk": "pdr.simulate.levels",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())

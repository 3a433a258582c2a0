"""The tracked device axis of the heading step: the walking axis and its turn about up (compiled)."""

from __future__ import annotations

import math

from pdr.heading_step.jit import alloc, inner, pyjit
from pdr.heading_step.layout import (
    B0,
    BW,
    CO_A1,
    CO_R_REF,
    CO_T_REF,
    LEVEL_SIN,
    O_CO,
    O_TL,
    P_AXIS,
    P_AXIS_ON,
    SIN_B0,
    STEEP_SIN,
    TL_C,
    TL_KX,
    TL_KY,
    TL_KZ,
    TL_S,
    TL_TURN,
)


@pyjit
def walk_axis_yz(uy):
    """:func:`pdr.frames.walking_axis_device` for a unit up: (axis_y, axis_z) (axis_x is 0)."""
    if uy <= SIN_B0:
        return 1.0, 0.0  # pitch at most 60°: device +y exactly
    sp = uy if uy <= 1.0 else 1.0
    tt = (math.asin(sp) - B0) / BW
    if tt <= 0.0:
        return 1.0, 0.0
    if tt >= 1.0:
        return 0.0, -1.0
    f = tt * tt * (3.0 - 2.0 * tt)
    fc = f * math.sqrt(max(1.0 - sp * sp, 0.0))
    s = fc / (fc + (1.0 - f) * sp)
    return 1.0 - s, 0.0 - s


@inner
def tracked_axis(p, uy):
    """The tracked device axis: the fixed one, or the walking axis at up ``(·, uy, ·)``."""
    if p[P_AXIS_ON] != 0.0:
        return p[P_AXIS], p[P_AXIS + 1], p[P_AXIS + 2]
    ay, az = walk_axis_yz(uy)
    return 0.0, ay, az


@pyjit
def turn_between(ux, uy, uz, rx, ry, rz, ax, ay, az):
    """Clockwise angle about up ``u`` from the horizontal direction of ``r`` to that of ``a``, rad.

    ``u·(r_h × a_h) = u·(r × a)`` and ``r_h·a_h = r·a − (u·r)(u·a)`` (the parts along up drop out).
    """
    cx, cy, cz = ry * az - rz * ay, rz * ax - rx * az, rx * ay - ry * ax
    return -math.atan2(ux * cx + uy * cy + uz * cz,
                       rx * ax + ry * ay + rz * az - (ux * rx + uy * ry + uz * rz) * (ux * ax + uy * ay + uz * az))


@inner
def axis_turn(ux, uy, uz, ax, ay, az):
    """Clockwise angle about up from device +y's horizontal direction to the axis ``a``'s, rad."""
    if az == 0.0 and ax == 0.0:
        return 0.0
    return turn_between(ux, uy, uz, 0.0, 1.0, 0.0, ax, ay, az)


@alloc
def axis_turn_rows(u, a, out):
    """:func:`axis_turn` per row of unit ups ``u`` (N, 3) and axes ``a`` (N, 3)."""
    for i in range(u.shape[0]):
        out[i] = axis_turn(u[i, 0], u[i, 1], u[i, 2], a[i, 0], a[i, 1], a[i, 2])


@inner
def unit_axis(i):
    """Device axis ``i`` (1: x, 2: y, 3: z) as a unit vector."""
    return (1.0 if i == 1 else 0.0), (1.0 if i == 2 else 0.0), (1.0 if i == 3 else 0.0)


@inner
def level_turn(ux, uy, uz, ax, ay, az, was_steep):
    """(i, angle): a steep axis ``a``'s most level device axis ``i`` and the angle from it to ``a`` about up.

    ``i``: 1, 2, 3 for device x, y, z (the one at most 35.3° from level); (0, 0) when ``a`` is not steep.
    Steep above :data:`STEEP_SIN`, and level again below :data:`LEVEL_SIN`.
    """
    if abs(ux * ax + uy * ay + uz * az) <= (LEVEL_SIN if was_steep else STEEP_SIN):
        return 0, 0.0
    x, y, z = abs(ux), abs(uy), abs(uz)
    i = 1 if (x <= y and x <= z) else (2 if y <= z else 3)
    rx, ry, rz = unit_axis(i)
    return i, turn_between(ux, uy, uz, rx, ry, rz, ax, ay, az)


@inner
def axis_turned(p, st, px, py, pz, ux, uy, uz):
    """Azimuth change of the tracked axis over one gyroscope sample (exact kinematics, no yaw).

    The body turns by ``E = exp([ω Δt]×)`` (the tilt's turn of this sample); in the levelled
    frame of the previous up ``p`` an axis ``r`` goes to ``E r``: its change is the clockwise angle
    about ``p`` between their horizontal parts (``−ω·û Δt`` for a horizontal axis). A level tracked
    axis is its own ``r``. A steep one (:data:`STEEP_SIN`) has no well-defined azimuth of its own: it
    turns as its most level device axis ``r`` does plus the change of the angle from ``r`` to it, and
    that angle is taken at this sample's up ``u`` against the last sample's, so the tilt's corrections
    in between turn it too. Taking the steep axis through the vertical then leaves no error behind.
    """
    ax0, ay0, az0 = tracked_axis(p, py)
    ax1, ay1, az1 = tracked_axis(p, uy)
    st[O_CO + CO_A1], st[O_CO + CO_A1 + 1], st[O_CO + CO_A1 + 2] = ax1, ay1, az1
    r_prev, t_prev = int(st[O_CO + CO_R_REF]), st[O_CO + CO_T_REF]
    i, t1 = level_turn(ux, uy, uz, ax1, ay1, az1, r_prev != 0)
    st[O_CO + CO_R_REF], st[O_CO + CO_T_REF] = float(i), t1
    extra = 0.0
    if i != 0:  # steep: through the level axis i
        qx, qy, qz = ax0, ay0, az0
        ax0, ay0, az0 = unit_axis(i)
        ax1, ay1, az1 = ax0, ay0, az0
        if r_prev != i:  # steep from this sample on, or another level axis: the angle at the last up
            t_prev = turn_between(px, py, pz, ax0, ay0, az0, qx, qy, qz)
        extra = (t1 - t_prev + math.pi) % (2.0 * math.pi) - math.pi  # wrapped to [−π, π)
    if st[O_TL + TL_TURN] != 0.0:  # Rodrigues: E a = a cosθ + (k × a) sinθ + k (k·a)(1 − cosθ)
        c, sn = st[O_TL + TL_C], st[O_TL + TL_S]
        kx, ky, kz = st[O_TL + TL_KX], st[O_TL + TL_KY], st[O_TL + TL_KZ]
        ka = (kx * ax1 + ky * ay1 + kz * az1) * (1.0 - c)
        bx = ax1 * c + (ky * az1 - kz * ay1) * sn + kx * ka
        by = ay1 * c + (kz * ax1 - kx * az1) * sn + ky * ka
        bz = az1 * c + (kx * ay1 - ky * ax1) * sn + kz * ka
    else:
        bx, by, bz = ax1, ay1, az1
    d0 = ax0 * px + ay0 * py + az0 * pz
    h0x, h0y, h0z = ax0 - d0 * px, ay0 - d0 * py, az0 - d0 * pz
    d1 = bx * px + by * py + bz * pz
    h1x, h1y, h1z = bx - d1 * px, by - d1 * py, bz - d1 * pz
    cr = px * (h0y * h1z - h0z * h1y) + py * (h0z * h1x - h0x * h1z) + pz * (h0x * h1y - h0y * h1x)
    return extra - math.atan2(cr, h0x * h1x + h0y * h1y + h0z * h1z)

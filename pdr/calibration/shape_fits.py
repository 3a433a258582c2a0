r"""The fits themselves, on plain arrays: the paper's 2-D method and the better ones beside it.

Each returns centre and matrix such that ``S (p − c)`` lies on a circle /
sphere of the stated radius; :func:`pdr.calibration.fit_calibration` wraps
them into a :class:`~pdr.calibration.MagCalibration` with its quality.

References
----------
D. Lee, J. Oh, "A Study on magnetic sensor calibration for indoor smartphone
position tracking": hard iron eqs. 3–4, soft iron eqs. 6–11.
Q. Li, J. G. Griffiths, "Least squares ellipsoid specific fitting", Geometric
Modeling and Processing 2004, pp. 335–340 (ellipsoid).
R. Halíř, J. Flusser, "Numerically stable direct least squares fitting of
ellipses", WSCG 1998 (2-D conic).
"""

from __future__ import annotations

import numpy as np

from pdr.errors import CalibrationError

__all__ = [
    "hard_iron_minmax",
    "paper_soft_iron_2d",
    "fit_sphere",
    "fit_ellipsoid",
    "fit_conic2d",
    "fit_circle_in_plane",
    "rot2",
]


def rot2(theta_rad: float) -> np.ndarray:
    """2-D rotation matrix by ``theta`` (counter-clockwise positive)."""
    c, s = np.cos(theta_rad), np.sin(theta_rad)
    return np.array([[c, -s], [s, c]])


def hard_iron_minmax(p: np.ndarray) -> np.ndarray:
    """The paper's hard-iron offset, eqs. 3–4: ``(max + min) / 2`` per column.

    >>> hard_iron_minmax(np.array([[1.0, -2.0], [5.0, 4.0]])).tolist()
    [3.0, 1.0]
    """
    p = np.asarray(p, dtype=np.float64)
    return 0.5 * (p.max(axis=0) + p.min(axis=0))


def _ratio_half_ranges(q: np.ndarray) -> float:
    # eq. 10 (reconstructed): ratio of the y half-range to the x half-range
    rx = 0.5 * (q[:, 0].max() - q[:, 0].min())
    ry = 0.5 * (q[:, 1].max() - q[:, 1].min())
    if not (rx > 0 and ry > 0):
        raise CalibrationError(f"paper soft iron: the locus has no extent (half-ranges {rx:.3g}, {ry:.3g} µT)")
    return ry / rx


def paper_soft_iron_2d(p_centered: np.ndarray) -> tuple[np.ndarray, float, dict[str, float]]:
    """The paper's two-pass soft-iron correction of a centred 2-D locus (eqs. 6–11).

    1. r = the farthest point's distance (major semi-axis), q = the nearest
       (minor semi-axis), θ = the major axis's angle (eqs. 6–8). With noise a
       single farthest point is jittery, so θ is the doubled-angle mean of the
       farthest 2 % of points (the same point in the noise-free case).
    2. Rotate by −θ (eq. 9), ratio = y half-range / x half-range (eq. 10),
       divide y by it: nearly a circle.
    3. Rotate back by +θ (eq. 11), ratio again, divide y again: a circle.

    The result is one linear map ``M = diag(1, 1/k2) R(θ) diag(1, 1/k1) R(−θ)``.

    Parameters
    ----------
    p_centered : (N, 2) float, µT, hard iron already removed.

    Returns
    -------
    M : (2, 2) float
        Maps the locus onto a circle of radius ``r`` (the major semi-axis kept).
    r : float
        Circle radius, µT.
    parts : dict
        ``r``, ``q``, ``theta_deg``, ``ratio1``, ``ratio2``.
    """
    p = np.asarray(p_centered, dtype=np.float64)
    rad = np.hypot(p[:, 0], p[:, 1])
    r = float(rad.max())
    q = float(rad.min())
    k = max(1, int(0.02 * p.shape[0]))
    far = np.argsort(rad)[-k:]
    ang2 = 2.0 * np.arctan2(p[far, 1], p[far, 0])
    theta = 0.5 * float(np.arctan2(np.sin(ang2).mean(), np.cos(ang2).mean()))
    r_m = rot2(-theta)
    q1 = p @ r_m.T
    k1 = _ratio_half_ranges(q1)
    d1 = np.diag([1.0, 1.0 / k1])
    q1 = q1 @ d1.T
    q2 = q1 @ rot2(theta).T
    k2 = _ratio_half_ranges(q2)
    d2 = np.diag([1.0, 1.0 / k2])
    m = d2 @ rot2(theta) @ d1 @ r_m
    # keep the x half-range: the paper scales only y, so the radius stays that of x
    q3 = q2 @ d2.T
    radius = float(0.5 * (q3[:, 0].max() - q3[:, 0].min()))
    return m, radius, {"r": r, "q": q, "theta_deg": float(np.degrees(theta)), "ratio1": k1, "ratio2": k2}


def fit_sphere(p: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere (4 parameters): ``|p − c|² = r²`` linearised.

    ``|p|² = 2 p·c + (r² − |c|²)`` solved for ``c`` and ``r`` by linear least squares.

    Returns
    -------
    c : (3,) centre, µT; r : radius, µT.

    Raises
    ------
    CalibrationError
        Degenerate data (rank-deficient system) or a negative squared radius.
    """
    p = np.asarray(p, dtype=np.float64)
    mu = p.mean(axis=0)
    q = p - mu  # centring keeps the system well conditioned
    a = np.column_stack([2.0 * q, np.ones(q.shape[0])])
    b = np.einsum("ij,ij->i", q, q)
    sol, _, rank, sv = np.linalg.lstsq(a, b, rcond=None)
    if rank < 4 or sv[-1] < 1e-9 * sv[0]:
        raise CalibrationError(f"sphere fit: the data are degenerate (rank {rank} of 4)")
    c = sol[:3]
    r2 = sol[3] + c @ c
    if not r2 > 0:
        raise CalibrationError(f"sphere fit: negative squared radius {r2:.3g} µT²")
    return c + mu, float(np.sqrt(r2))


def _sqrtm_spd(m: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh(m)
    return (v * np.sqrt(w)) @ v.T


def fit_ellipsoid(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Ellipsoid-specific least squares (Li & Griffiths 2004): full centre and symmetric S.

    Fits ``a x² + b y² + c z² + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0``
    under the ellipsoid constraint ``4J − I² = 1`` (I = a+b+c, J = ab+bc+ca−f²−g²−h²)
    as a generalised eigenproblem, then writes it as ``|S (p − c)| = B`` with S
    symmetric positive definite and B the geometric mean of the semi-axes
    (so ``det S = 1``: the scale of the field is kept, soft iron only reshapes).

    Returns
    -------
    c : (3,) centre, µT; S : (3, 3) symmetric; B : float, µT.

    Raises
    ------
    CalibrationError
        No ellipsoid solution (degenerate data) or a non-positive-definite shape.
    """
    x = np.asarray(p, dtype=np.float64)
    mu = x.mean(axis=0)
    scale = float(np.sqrt(((x - mu) ** 2).sum(axis=1).mean()))
    if not scale > 0:
        raise CalibrationError("ellipsoid fit: constant data (no spread)")
    q = (x - mu) / scale
    X, Y, Z = q[:, 0], q[:, 1], q[:, 2]
    d = np.column_stack([X * X, Y * Y, Z * Z, 2 * Y * Z, 2 * X * Z, 2 * X * Y, 2 * X, 2 * Y, 2 * Z, np.ones_like(X)])
    s = d.T @ d
    s11, s12, s22 = s[:6, :6], s[:6, 6:], s[6:, 6:]
    try:
        s22_inv_s21 = np.linalg.solve(s22, s12.T)
    except np.linalg.LinAlgError:
        raise CalibrationError("ellipsoid fit: the data are degenerate (singular linear block)") from None
    k = 4.0
    c1 = np.zeros((6, 6))
    c1[:3, :3] = k / 2 - 1
    np.fill_diagonal(c1[:3, :3], -1.0)
    c1[3, 3] = c1[4, 4] = c1[5, 5] = -k
    c1_inv = np.linalg.inv(c1)
    m = c1_inv @ (s11 - s12 @ s22_inv_s21)
    w, v = np.linalg.eig(m)
    w = np.real(w)
    v = np.real(v)
    i = int(np.argmax(w))
    # exact (noise-free) data fit with eigenvalue 0, which rounding may put just below it
    if not w[i] > -1e-9 * float(np.max(np.abs(w))):
        raise CalibrationError("ellipsoid fit: no ellipsoid solution (no positive eigenvalue)")
    v1 = v[:, i]
    v2 = -s22_inv_s21 @ v1
    a_, b_, c_, f_, g_, h_ = v1
    mq = np.array([[a_, h_, g_], [h_, b_, f_], [g_, f_, c_]])
    n = v2[:3]
    dd = v2[3]
    try:
        centre = -np.linalg.solve(mq, n)
    except np.linalg.LinAlgError:
        raise CalibrationError("ellipsoid fit: singular quadric") from None
    kk = centre @ mq @ centre - dd
    mn = mq / kk
    ev = np.linalg.eigvalsh(mn)
    if not np.all(ev > 0):
        raise CalibrationError(f"ellipsoid fit: the quadric is not an ellipsoid (eigenvalues {np.round(ev, 4)})")
    s_unit = _sqrtm_spd(mn)
    semi = 1.0 / np.sqrt(ev)
    b_field = float(np.prod(semi) ** (1.0 / 3.0))
    s_mat = b_field * s_unit  # maps to radius b_field in normalised units; det(S) = 1
    return centre * scale + mu, s_mat, b_field * scale


def fit_conic2d(p: np.ndarray, radius: str = "geometric") -> tuple[np.ndarray, np.ndarray, float]:
    """Direct least-squares ellipse (Halíř & Flusser 1998): centre and symmetric 2-D correction.

    Parameters
    ----------
    p : (N, 2) float, µT.
    radius : ``"geometric"`` (geometric mean of the semi-axes, det B = 1) or
        ``"major"`` (the major semi-axis: a tilted circle's projection keeps it).

    Returns
    -------
    c : (2,) centre; B : (2, 2) symmetric, ``|B (p − c)| = R``; R : float, µT.
    """
    x = np.asarray(p, dtype=np.float64)
    mu = x.mean(axis=0)
    scale = float(np.sqrt(((x - mu) ** 2).sum(axis=1).mean()))
    if not scale > 0:
        raise CalibrationError("conic fit: constant data (no spread)")
    q = (x - mu) / scale
    X, Y = q[:, 0], q[:, 1]
    d1 = np.column_stack([X * X, X * Y, Y * Y])
    d2 = np.column_stack([X, Y, np.ones_like(X)])
    s1, s2, s3 = d1.T @ d1, d1.T @ d2, d2.T @ d2
    try:
        t = -np.linalg.solve(s3, s2.T)
    except np.linalg.LinAlgError:
        raise CalibrationError("conic fit: the data are degenerate (collinear points)") from None
    m = s1 + s2 @ t
    m = np.array([m[2] / 2.0, -m[1], m[0] / 2.0])
    w, v = np.linalg.eig(m)
    v = np.real(v)
    cond = 4 * v[0] * v[2] - v[1] ** 2
    ok = np.flatnonzero(cond > 0)
    if ok.size == 0:
        raise CalibrationError("conic fit: no ellipse solution (the points do not bend around a centre)")
    a1 = v[:, ok[0]]
    a2 = t @ a1
    A, B, C = a1
    D, E, F = a2
    qm = np.array([[A, B / 2.0], [B / 2.0, C]])
    try:
        centre = np.linalg.solve(2.0 * qm, -np.array([D, E]))
    except np.linalg.LinAlgError:
        raise CalibrationError("conic fit: singular conic") from None
    kk = centre @ qm @ centre - F
    qn = qm / kk
    ev = np.linalg.eigvalsh(qn)
    if not np.all(ev > 0):
        raise CalibrationError(f"conic fit: the conic is not an ellipse (eigenvalues {np.round(ev, 4)})")
    semi = 1.0 / np.sqrt(ev)
    r = float(np.sqrt(semi.prod())) if radius == "geometric" else float(semi.max())
    b_mat = r * _sqrtm_spd(qn)
    return centre * scale + mu, b_mat, r * scale


def fit_circle_in_plane(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Circle through 3-D points lying near a plane: centre, unit normal, radius.

    The plane by SVD of the centred points, then a linear circle fit (Kåsa) in
    the plane's coordinates. Used when a turn in place leaves the sphere's
    centre undetermined along the turn axis.
    """
    x = np.asarray(p, dtype=np.float64)
    mu = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - mu, full_matrices=False)
    e1, e2, normal = vt[0], vt[1], vt[2]
    u = np.column_stack([(x - mu) @ e1, (x - mu) @ e2])
    a = np.column_stack([2 * u, np.ones(len(u))])
    b = (u * u).sum(axis=1)
    sol = np.linalg.lstsq(a, b, rcond=None)[0]
    c2 = sol[:2]
    r = float(np.sqrt(max(sol[2] + c2 @ c2, 0.0)))
    return mu + c2[0] * e1 + c2[1] * e2, normal, r

"""Vectorized parsing of decimal numbers straight from a file's bytes.

The readers locate the fields of the lines they want (start and end offsets
into the file's bytes) with numpy and turn all of them into float64 at once
here: no Python loop per line or per number. The conversion is exact (the
same double as Python's ``float()``):

- mantissas of at most 15 significant digits with a decimal exponent of at
  most 22 take Clinger's fast path: ``m * 10**e`` or ``m / 10**-e``, both
  operands exact in float64, so one correctly rounded IEEE operation;
- up to 19 digits (``repr`` of a float64 has up to 17) are divided in the
  80-bit extended type where the platform has it (64-bit mantissa, so ``m``
  and ``10**k`` for ``k <= 27`` are exact), and the result rounded to double;
  the one case where that double rounding can differ from a single rounding
  (the extended result lies exactly halfway between two doubles) is detected
  and sent to the slow path;
- everything else (``nan``, ``inf``, long mantissas, odd text) goes through
  Python's ``float()``, field by field; a field that is not a number is
  reported as not ok.
"""

from __future__ import annotations

import numpy as np

__all__ = ["parse_numbers", "field_text"]

_POW10 = 10.0 ** np.arange(23)
_POW10_U = np.array([10**k for k in range(20)], dtype=np.uint64)
_HAVE_LD = np.finfo(np.longdouble).nmant >= 63
_POW10_LD = np.array([10**k for k in range(28)], dtype=np.longdouble) if _HAVE_LD else None
_MAXW = 26  # longer fields go to the slow path
_CHUNK = 262144


def field_text(data: bytes, fs: int, fe: int) -> str:
    """The text of one field (for error messages), shortened to 40 characters."""
    s = data[fs:fe].decode("utf-8", "replace")
    return s if len(s) <= 40 else s[:37] + "..."


def parse_numbers(
    buf: np.ndarray, fs: np.ndarray, fe: np.ndarray, data: bytes | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Parse fields ``buf[fs[i]:fe[i]]`` as decimal numbers.

    Parameters
    ----------
    buf : (L,) uint8, the file's bytes (``np.frombuffer(data, np.uint8)``).
    fs, fe : (n,) int, start (inclusive) and end (exclusive) offset of each field.
    data : bytes, optional
        The same bytes as ``buf`` (saves a copy on the slow path).

    Returns
    -------
    values : (n,) float64 (``nan`` where not ok)
    ok : (n,) bool, False where the field is not a number (empty included).
    """
    fs = np.asarray(fs, dtype=np.int64)
    fe = np.asarray(fe, dtype=np.int64)
    n = fs.shape[0]
    out = np.full(n, np.nan)
    ok = np.zeros(n, dtype=bool)
    if n == 0:
        return out, ok
    slow = np.zeros(n, dtype=bool)
    for a in range(0, n, _CHUNK):
        b = min(n, a + _CHUNK)
        _parse_chunk(buf, fs[a:b], fe[a:b], out[a:b], ok[a:b], slow[a:b])
    idx = np.flatnonzero(slow)
    if idx.size:
        if data is None:
            data = buf.tobytes()
        for i in idx.tolist():
            try:
                out[i] = float(data[fs[i] : fe[i]])
                ok[i] = True
            except ValueError:
                out[i] = np.nan
                ok[i] = False
    return out, ok


def _parse_chunk(
    buf: np.ndarray, fs: np.ndarray, fe: np.ndarray, out: np.ndarray, ok: np.ndarray, slow: np.ndarray
) -> None:
    ln = fe - fs
    W = int(min(_MAXW, max(1, int(ln.max()))))
    cols = np.arange(W)
    active = cols[None, :] < ln[:, None]
    idx = np.minimum(fs[:, None] + cols[None, :], buf.shape[0] - 1)
    M = np.where(active, buf[idx], 0)
    del idx
    D = M - np.uint8(48)
    isd = (D < 10) & active
    isE = ((M | np.uint8(32)) == 101) & active
    nE = isE.sum(axis=1)
    epos = np.where(nE > 0, np.argmax(isE, axis=1), ln)
    before_e = cols[None, :] < epos[:, None]
    mdig = isd & before_e
    edig = isd & ~before_e
    isdot = (M == 46) & active
    ndot = isdot.sum(axis=1)
    dotpos = np.where(ndot > 0, np.argmax(isdot, axis=1), W + 1)
    sign = (M == 45) | (M == 43)
    sign_ok = sign & ((cols[None, :] == 0) | (cols[None, :] == (epos[:, None] + 1)))
    allowed = isd | isE | isdot | sign_ok
    nmd = mdig.sum(axis=1)
    ned = edig.sum(axis=1)
    good = (
        (allowed.sum(axis=1) == ln)
        & (nE <= 1)
        & (ndot <= 1)
        & (dotpos < epos + (dotpos == W + 1) * (W + 2))
        & (nmd >= 1)
        & ((nE == 0) | (ned >= 1))
        & (ln <= _MAXW)
        & (ned <= 4)
    )
    # significant digits: skip leading zeros of the mantissa
    csum_nz = np.cumsum(mdig & (D > 0), axis=1)
    sig = mdig & (csum_nz > 0)
    nsig = sig.sum(axis=1)
    good &= nsig <= 19
    # mantissa as an integer: digit * 10**(significant digits to its right)
    rc = nsig[:, None] - np.cumsum(sig, axis=1)
    Dm = np.where(sig, D, 0).astype(np.uint64)
    m = (Dm * _POW10_U[np.clip(rc, 0, 19)]).sum(axis=1, dtype=np.uint64)
    rce = ned[:, None] - np.cumsum(edig, axis=1)
    ev = (np.where(edig, D, 0).astype(np.int64) * _POW10_U[np.clip(rce, 0, 19)].astype(np.int64)).sum(axis=1)
    eneg = M[np.arange(M.shape[0]), np.minimum(epos + 1, W - 1)] == 45
    ev = np.where((nE > 0) & eneg, -ev, ev)
    frac = (mdig & (cols[None, :] > dotpos[:, None])).sum(axis=1)
    e10 = ev - frac
    neg = M[:, 0] == 45
    fast = good & (nsig <= 15) & (np.abs(e10) <= 22)
    mf = m.astype(np.float64)
    p = _POW10[np.clip(np.abs(e10), 0, 22)]
    v = np.where(e10 >= 0, mf * p, mf / p)
    done = fast.copy()
    if _HAVE_LD:
        ext = good & ~fast & (np.abs(e10) <= 27) & (m > 0)
        if ext.any():
            j = np.flatnonzero(ext)
            mj = m[j].astype(np.longdouble)
            pj = _POW10_LD[np.abs(e10[j])]
            q = np.where(e10[j] >= 0, mj * pj, mj / pj)
            d = q.astype(np.float64)
            dl = d.astype(np.longdouble)
            up = np.nextafter(d, np.inf).astype(np.longdouble)
            dn = np.nextafter(d, -np.inf).astype(np.longdouble)
            mid = (q == (dl + up) / 2) | (q == (dl + dn) / 2) | (e10[j] >= 0) & (mj * pj > 2**64)
            v[j] = d
            done[j[~mid]] = True
    zero = good & (m == 0)
    v[zero] = 0.0
    done |= zero
    v = np.where(neg, -v, v)
    out[done] = v[done]
    ok[done] = True
    slow[~done] = True

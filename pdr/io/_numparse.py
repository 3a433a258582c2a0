"""Vectorized, exact parsing of decimal numbers straight from a file's bytes.

The readers locate the fields they want (start and end offsets into the
file's bytes) with numpy and convert all of them to float64 at once here,
with no Python loop per number. The result is the same double as Python's
``float()`` (tested bit for bit):

- each field is copied right-aligned into a row of 16 bytes (a strided view
  of the buffer, one row copy per field);
- its digits form an integer mantissa ``m`` (at most 15 digits, so ``m`` and
  every partial sum are exact in float64) and ``k`` digits follow the dot;
  an ``E``/``e`` exponent is parsed the same way;
- the value is ``m / 10**k`` (or ``m * 10**e``): both operands exact, one
  correctly rounded IEEE operation (Clinger's fast path, ``|e| <= 22``);
- anything else (more than 15 digits, ``nan``, ``inf``, odd text) goes
  through Python's ``float()`` field by field; a field that is not a
  number is reported as not ok.
"""

from __future__ import annotations

import numpy as np

__all__ = ["parse_numbers", "field_text"]

_W = 16
_COL = np.arange(_W)
_P = 10.0 ** (_W - 1 - _COL)  # weight of a digit in column j when no dot follows it
_P_LEFT = np.where(_COL < _W - 1, 10.0 ** (_W - 2 - _COL), 0.0)  # ... when the dot follows it
_POW10 = 10.0 ** np.arange(23)
_CHUNK = 131072


def field_text(data: bytes, fs: int, fe: int) -> str:
    """The text of one field (for error messages), shortened to 40 characters."""
    s = data[fs:fe].decode("utf-8", "replace")
    return s if len(s) <= 40 else s[:37] + "..."


def _rows(pad: np.ndarray, fe: np.ndarray) -> np.ndarray:
    """(n, 16) copies of the 16 bytes ending at each ``fe`` (``pad`` has 16 zero bytes in front)."""
    view = np.lib.stride_tricks.as_strided(pad, shape=(pad.shape[0] - _W + 1, _W), strides=(1, 1), writeable=False)
    return view[fe]


def _decimal(M: np.ndarray, ln: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Right-aligned fields -> (mantissa m, digits after the dot k, negative, ok)."""
    active = _COL[None, :] >= (_W - ln)[:, None]
    D = M - np.uint8(48)
    isd = (D < 10) & active
    isdot = (M == 46) & active
    first = _COL[None, :] == (_W - ln)[:, None]
    sign = ((M == 45) | (M == 43)) & first
    ndot = isdot.sum(axis=1)
    nd = isd.sum(axis=1)
    ok = ((isd | isdot | sign).sum(axis=1) == ln) & (ndot <= 1) & (nd >= 1) & (nd <= 15) & (ln <= _W) & (ln > 0)
    dpos = np.where(ndot > 0, np.argmax(isdot, axis=1), _W)
    Df = np.where(isd, D, 0).astype(np.float64)
    # digits left of the dot weigh 10**(14-j) (the dot takes a column), the others 10**(15-j)
    left = (_COL[None, :] < dpos[:, None]) & (ndot > 0)[:, None]
    m = np.where(left, 0.0, Df) @ _P + np.where(left, Df, 0.0) @ _P_LEFT
    k = np.where(ndot > 0, _W - 1 - dpos, 0)
    neg = (M[np.arange(M.shape[0]), np.clip(_W - ln, 0, _W - 1)] == 45) & (ln > 0)
    return m, k, neg, ok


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
    pad = np.concatenate((np.zeros(_W, np.uint8), np.asarray(buf, dtype=np.uint8)))
    slow = np.zeros(n, dtype=bool)
    for a in range(0, n, _CHUNK):
        b = min(n, a + _CHUNK)
        _chunk(pad, fs[a:b], fe[a:b], out[a:b], ok[a:b], slow[a:b])
    idx = np.flatnonzero(slow)
    if idx.size:
        if data is None:
            data = np.asarray(buf, dtype=np.uint8).tobytes()
        for i in idx.tolist():
            try:
                out[i] = float(data[fs[i] : fe[i]])
                ok[i] = True
            except ValueError:
                out[i] = np.nan
                ok[i] = False
    return out, ok


def _chunk(pad: np.ndarray, fs: np.ndarray, fe: np.ndarray, out: np.ndarray, ok: np.ndarray, slow: np.ndarray) -> None:
    ln = fe - fs
    M = _rows(pad, fe)  # row r of the view ends at buf[r]: the 16-byte pad offsets the window
    isE = ((M | np.uint8(32)) == 101) & (_COL[None, :] >= (_W - ln)[:, None])
    hasE = isE.any(axis=1)
    m, k, neg, good = _decimal(M, ln)
    good &= ~hasE
    v = m / _POW10[np.clip(k, 0, 22)]
    done = good & (k <= 22)
    if hasE.any():
        j = np.flatnonzero(hasE & (ln <= _W))
        if j.size:
            epos_rel = np.argmax(isE[j], axis=1) - _W  # position of E relative to the field end (negative)
            me = fe[j] + epos_rel  # mantissa ends at E
            Mm = _rows(pad, me)
            mm, mk, mneg, mok = _decimal(Mm, me - fs[j])
            Me = _rows(pad, fe[j])
            el = -epos_rel - 1
            em, ek, eneg, eok = _decimal(Me, el)
            e10 = np.where(eneg, -em, em) - mk
            fine = mok & eok & (ek == 0) & (np.abs(e10) <= 22)
            ae = np.clip(np.abs(e10), 0, 22).astype(np.int64)
            ve = np.where(e10 >= 0, mm * _POW10[ae], mm / _POW10[ae])
            v[j] = ve
            neg[j] = mneg
            done[j] = fine
    v = np.where(neg, -v, v)
    out[done] = v[done]
    ok[done] = True
    slow[~done] = True

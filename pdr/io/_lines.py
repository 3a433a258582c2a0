"""Line and field bookkeeping on a file's bytes, vectorized with numpy.

A reader turns the whole file into a :class:`Lines` object once (line
starts/ends and the positions of every separator, found with numpy), picks
the lines it wants by comparing a field against known tokens, and parses the
numeric fields of those lines in one go with :func:`parse_rows`. No Python
loop runs per line; the only per-item Python work is a ``bytes.join`` over
runs of consecutive wanted lines.

Parsing: the wanted lines are joined, the non-numeric fields blanked and the
separators turned into spaces, and ``np.fromstring`` (C ``strtod``, exact)
reads every number at once. Should that not read exactly the expected count
of numbers (a garbage byte, an empty field), the slow path parses field by
field with :func:`pdr.io._numparse.parse_numbers` and reports the first bad
field with its line number.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pdr.errors import TraceError
from pdr.io._numparse import field_text, parse_numbers

__all__ = ["Lines", "split_lines", "drop_truncated_last", "field_equals", "parse_lines", "parse_rows", "take", "line_text"]


@dataclass(frozen=True)
class Lines:
    r"""Where the lines and fields of a file are.

    Attributes
    ----------
    path : str, for messages.
    data : bytes, the file.
    buf : (L,) uint8 view of ``data``.
    starts, ends : (n,) int64; line i is ``data[starts[i]:ends[i]]`` (no newline, no ``\r``).
    seps : (S,) int64, offsets of every separator byte.
    first : (n,) int64, index into ``seps`` of each line's first separator.
    nsep : (n,) int64, separators in each line (fields = nsep + 1).
    terminated : bool, whether the file ends with a newline.
    """

    path: str
    data: bytes
    buf: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    seps: np.ndarray
    first: np.ndarray
    nsep: np.ndarray
    terminated: bool

    def __len__(self) -> int:
        return int(self.starts.shape[0])

    def field_bounds(self, idx: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Start and end offsets of field ``k`` of lines ``idx`` (lines must have > k separators or k == nsep)."""
        starts = self.starts[idx] if k == 0 else self.seps[self.first[idx] + k - 1] + 1
        last = self.nsep[idx] == k
        j = np.minimum(self.first[idx] + k, max(0, self.seps.shape[0] - 1))
        ends = np.where(last, self.ends[idx], self.seps[j] if self.seps.size else self.ends[idx])
        return starts, ends


def split_lines(data: bytes, sep: bytes, path: str = "") -> Lines:
    r"""Index the lines and ``sep``-separated fields of ``data``.

    Parameters
    ----------
    data : the file's bytes.
    sep : one separator byte, e.g. ``b"\t"``, ``b","``, ``b";"``.
    path : the file, for messages.
    """
    buf = np.frombuffer(data, dtype=np.uint8)
    nl = np.flatnonzero(buf == 10)
    L = buf.shape[0]
    terminated = L > 0 and buf[-1] == 10
    starts = np.concatenate(([0], nl + 1))
    ends = np.concatenate((nl, [L]))
    if terminated:
        starts, ends = starts[:-1], ends[:-1]
    # strip a trailing \r (files written on Windows)
    cr = (ends > starts) & (buf[np.maximum(ends - 1, 0)] == 13) if L else np.zeros(0, bool)
    ends = ends - cr
    seps = np.flatnonzero(buf == sep[0])
    first = np.searchsorted(seps, starts)
    nsep = np.searchsorted(seps, ends) - first
    return Lines(path, data, buf, starts.astype(np.int64), ends.astype(np.int64), seps, first, nsep, bool(terminated))


def field_equals(lines: Lines, idx: np.ndarray, k: int, token: bytes) -> np.ndarray:
    """Mask over ``idx``: field ``k`` of the line equals ``token`` exactly."""
    idx = np.asarray(idx, dtype=np.int64)
    has = lines.nsep[idx] >= k
    out = np.zeros(idx.shape[0], dtype=bool)
    if not has.any():
        return out
    sub = idx[has]
    fs, fe = lines.field_bounds(sub, k)
    n = len(token)
    cand = (fe - fs) == n
    if n == 0:
        out[np.flatnonzero(has)[cand]] = True
        return out
    ci = np.flatnonzero(cand)
    if ci.size:
        g = lines.buf[fs[ci][:, None] + np.arange(n)[None, :]]
        same = (g == np.frombuffer(token, np.uint8)[None, :]).all(axis=1)
        pos = np.flatnonzero(has)[ci[same]]
        out[pos] = True
    return out


def line_text(lines: Lines, i: int) -> str:
    """Line ``i`` (0-based) as text for messages, shortened."""
    return field_text(lines.data, int(lines.starts[i]), int(lines.ends[i]))


def _all_fields(lines: Lines, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounds of every field of lines ``idx``: (fs, fe, line index per field)."""
    nf = lines.nsep[idx] + 1
    tot = int(nf.sum())
    li = np.repeat(idx, nf)
    k = np.arange(tot) - np.repeat(np.cumsum(nf) - nf, nf)
    sj = lines.first[li] + k
    S = lines.seps
    smax = max(0, S.shape[0] - 1)
    fs = np.where(k == 0, lines.starts[li], S[np.clip(sj - 1, 0, smax)] + 1 if S.size else 0)
    fe = np.where(k == nf[np.repeat(np.arange(idx.shape[0]), nf)] - 1, lines.ends[li], S[np.minimum(sj, smax)] if S.size else 0)
    return fs, fe, li


def parse_lines(
    lines: Lines, idx: np.ndarray, skip: Sequence[int] = (), what: str = ""
) -> tuple[np.ndarray, np.ndarray]:
    """Every field of lines ``idx`` as numbers, the ``skip`` fields set to 0.

    Parameters
    ----------
    lines : from :func:`split_lines`.
    idx : (n,) int, line indices in increasing order (any field counts).
    skip : field numbers that are not numeric (e.g. a type name): read as 0.
    what : a name for messages.

    Returns
    -------
    flat : (sum of field counts,) float64
    offs : (n,) int64; line ``idx[j]``'s fields are ``flat[offs[j]:offs[j] + nsep[idx[j]] + 1]``.

    Raises
    ------
    TraceError
        A field that is not a number: names the file, line, field and the text found.
    """
    idx = np.asarray(idx, dtype=np.int64)
    n = idx.shape[0]
    nf = lines.nsep[idx] + 1
    offs = np.concatenate(([0], np.cumsum(nf)[:-1])).astype(np.int64) if n else np.zeros(0, np.int64)
    if n == 0:
        return np.zeros(0), offs
    data, buf = lines.data, lines.buf
    # runs of consecutive wanted lines -> one slice each
    brk = np.flatnonzero(np.diff(idx) != 1) + 1
    r0 = np.concatenate(([0], brk))
    r1 = np.concatenate((brk, [n]))
    rs = lines.starts[idx[r0]]
    re_ = lines.ends[idx[r1 - 1]]
    joined = bytearray(b"\n".join([data[a:b] for a, b in zip(rs.tolist(), re_.tolist(), strict=True)]))
    J = np.frombuffer(joined, dtype=np.uint8)
    run_of = np.repeat(np.arange(r0.shape[0]), r1 - r0)
    run_new = np.concatenate(([0], np.cumsum(re_ - rs + 1)[:-1]))
    shift = (rs - run_new)[run_of]
    nskip = np.zeros(n, dtype=np.int64)
    for k in skip:
        has = np.flatnonzero(lines.nsep[idx] >= k)
        nskip[has] += 1
        if has.size == 0:
            continue
        fs, fe = lines.field_bounds(idx[has], k)
        w = int((fe - fs).max())
        if w > 0:
            cols = np.arange(w)[None, :]
            pos = (fs - shift[has])[:, None] + cols
            m = cols < (fe - fs)[:, None]
            J[pos[m]] = 32
    if lines.seps.size:
        sep = int(lines.buf[lines.seps[0]])
        if sep not in (32, 9):
            J[J == sep] = 32
    total = int(nf.sum())
    nnum = nf - nskip
    flat = None
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        try:
            flat = np.fromstring(bytes(joined), dtype=np.float64, sep=" ")
        except (ValueError, DeprecationWarning):
            flat = None
    if flat is not None and flat.shape[0] == int(nnum.sum()):
        if not skip:
            return flat, offs
        # put the numbers back in place, skipped fields as 0
        out = np.zeros(total)
        k = np.arange(total) - np.repeat(offs, nf)
        out[~np.isin(k, np.asarray(list(skip), dtype=np.int64))] = flat
        return out, offs
    # slow path: field by field, to find and name the bad one
    fs, fe, li = _all_fields(lines, idx)
    v, ok = parse_numbers(buf, fs, fe, data)
    k = np.arange(total) - np.repeat(offs, nf)
    sk = np.isin(k, np.asarray(list(skip), dtype=np.int64))
    v[sk] = 0.0
    ok |= sk
    if not ok.all():
        b = int(np.flatnonzero(~ok)[0])
        raise TraceError(
            f"{lines.path}:{int(li[b]) + 1}: expected a number in field {int(k[b]) + 1}"
            f"{' of a ' + what + ' line' if what else ''}, found {field_text(data, int(fs[b]), int(fe[b]))!r}"
        )
    return v, offs


def take(flat: np.ndarray, offs: np.ndarray, sel: np.ndarray, nf: int) -> np.ndarray:
    """Rows ``sel`` (indices into ``offs``) of ``nf`` fields each, (len(sel), nf)."""
    return flat[offs[sel][:, None] + np.arange(nf)[None, :]]


def parse_rows(lines: Lines, idx: np.ndarray, skip: Sequence[int] = (), what: str = "") -> np.ndarray:
    """Numeric fields of lines ``idx`` (all with the same field count) as an (n, k) float array.

    The ``skip`` fields are left out. See :func:`parse_lines` for errors.
    """
    idx = np.asarray(idx, dtype=np.int64)
    if idx.shape[0] == 0:
        return np.zeros((0, 0))
    nf = int(lines.nsep[idx[0]]) + 1
    flat, offs = parse_lines(lines, idx, skip, what)
    keep = [k for k in range(nf) if k not in set(skip)]
    return flat.reshape(-1, nf)[:, keep]


def drop_truncated_last(
    lines: Lines, rows: np.ndarray, bad: np.ndarray, rep, label: str, error: Callable[[int], TraceError]
) -> np.ndarray:
    """``rows`` without its malformed ones, when the only one is the file's unterminated last line.

    A recording cut off mid-write leaves one short last line: it is dropped with a
    warning (``"<label>: dropped the truncated last line N"``). Any other malformed
    line raises ``error(b)``, ``b`` the index in ``rows`` of the first bad one.

    Parameters
    ----------
    lines : the split file; rows : (M,) line indices; bad : (M,) bool, malformed rows.
    rep : the reader's Report; label : what the warning names (a stream, a member).
    """
    if not bad.any():
        return rows
    b = int(np.flatnonzero(bad)[0])
    li = int(rows[b])
    if li == len(lines) - 1 and not lines.terminated and int(bad.sum()) == 1:
        rep.warn(f"{label + ': ' if label else ''}dropped the truncated last line {li + 1}")
        return rows[~bad]
    raise error(b)

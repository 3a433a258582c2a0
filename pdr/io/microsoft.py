"""Reader of Microsoft Indoor Location Competition 2.0 traces (``*.txt``).

Format (tab-separated, one sample per line, ``#`` header lines)::

    <unix_ms> TYPE_ACCELEROMETER x y z accuracy                    m/s²
    <unix_ms> TYPE_GYROSCOPE x y z accuracy                        rad/s
    <unix_ms> TYPE_MAGNETIC_FIELD x y z accuracy                   µT (calibrated by Android)
    <unix_ms> TYPE_ROTATION_VECTOR x y z accuracy                  Android rotation vector (no w)
    <unix_ms> TYPE_*_UNCALIBRATED x y z bx by bz accuracy          raw + Android's own bias estimate
    <unix_ms> TYPE_WAYPOINT x_m y_m                                ground truth, floor-plan metres

Times are unix milliseconds, converted to seconds (``/ 1000``): the trace's
clock is unix time. Lines of different sensors interleave and are not in
time order: each stream is sorted and exact duplicate timestamps dropped
(counted in the warnings). Types pdr does not use (Wi-Fi, beacons...) are
skipped and counted in ``metadata.extra["ignored_types"]``; types that are
not documented at all are counted in a warning. Header fields become
metadata: ``startTime`` -> ``start_utc``, ``SiteID``/``FloorName`` ->
``site``/``floor_name``, ``Brand Model`` -> ``device``, everything else ->
``extra``.

The whole file is read as bytes and parsed with numpy (:mod:`pdr.io._lines`):
no Python loop per line.
"""

from __future__ import annotations

import datetime as _dt
import warnings
from pathlib import Path

import numpy as np

from pdr.io._lines import parse_lines, split_lines, take
from pdr.io._validate import Report, finish, make_stream
from pdr.trace import (
    ACC,
    ACC_UNCAL,
    GYRO,
    GYRO_UNCAL,
    MAG,
    MAG_UNCAL,
    ROTATION_VECTOR,
    GroundTruth,
    Trace,
    TraceMetadata,
)

__all__ = ["read_microsoft", "looks_like_microsoft"]

#: type -> (stream name, number of values before the accuracy, has bias)
_SENSOR_TYPES: dict[bytes, tuple[str, int, bool]] = {
    b"TYPE_ACCELEROMETER": (ACC, 3, False),
    b"TYPE_GYROSCOPE": (GYRO, 3, False),
    b"TYPE_MAGNETIC_FIELD": (MAG, 3, False),
    b"TYPE_ROTATION_VECTOR": (ROTATION_VECTOR, 3, False),
    b"TYPE_ACCELEROMETER_UNCALIBRATED": (ACC_UNCAL, 3, True),
    b"TYPE_GYROSCOPE_UNCALIBRATED": (GYRO_UNCAL, 3, True),
    b"TYPE_MAGNETIC_FIELD_UNCALIBRATED": (MAG_UNCAL, 3, True),
}
_WAYPOINT = b"TYPE_WAYPOINT"
#: documented types that pdr does not use
_OTHER_TYPES = (
    b"TYPE_WIFI",
    b"TYPE_BEACON",
    b"TYPE_BLUE",
    b"TYPE_BLU4",
    b"TYPE_DIST1",
    b"TYPE_DIST2",
    b"TYPE_SENSOR_MAGNETIC_FIELD_ACCURACY_CHANGED",
    b"TYPE_SENSOR_ACCELEROMETER_ACCURACY_CHANGED",
    b"TYPE_SENSOR_GYROSCOPE_ACCURACY_CHANGED",
)


def looks_like_microsoft(head: bytes) -> bool:
    """True when the first bytes look like a Microsoft Indoor Location trace."""
    return b"\tTYPE_" in head or (head.startswith(b"#\tstartTime:"))


def _header(lines_text: list[str], rep: Report) -> dict[str, str]:
    extra: dict[str, str] = {}
    for text in lines_text:
        parts = [p for p in text.lstrip("#").strip().split("\t") if p]
        kv = [p.split(":", 1) for p in parts if ":" in p]
        if not kv:
            continue
        if kv[0][0] == "type":  # a sensor description line
            key = f"sensor_type_{kv[0][1].strip()}"
            extra[key] = ", ".join(f"{k}={v}" for k, v in kv[1:])
            continue
        for k, v in kv:
            extra[k.strip()] = v.strip()
    return extra


def _fast_rows(data: bytes, path: str) -> tuple[dict[bytes, np.ndarray], dict[str, int], int, list[bytes]] | None:
    """The fast path: every wanted line parsed at once; None when anything is irregular.

    Returns per wanted type the (n, 1 + nvals) rows (time in ms first), the
    counts of other types, the count of unknown-type lines and the header line
    numbers; None sends the caller to the checked path, which locates and
    names the problem.
    """
    buf = np.frombuffer(data, dtype=np.uint8)
    Lb = buf.shape[0]
    if Lb == 0 or buf[-1] != 10:
        return None
    ctl = np.flatnonzero(buf < 11)  # tabs and newlines in one pass
    kind = buf[ctl]
    nl = ctl[kind == 10]
    tabs = ctl[kind == 9]
    starts = np.concatenate(([0], nl[:-1] + 1))
    ends = nl.copy()
    if (buf[np.maximum(ends - 1, 0)] == 13).any():
        return None
    nonempty = ends > starts
    first = buf[np.minimum(starts, Lb - 1)]
    head = np.flatnonzero(nonempty & (first == 35))
    body = np.flatnonzero(nonempty & (first != 35))
    if body.size == 0:
        return None
    st = starts[body]
    en = ends[body]
    if tabs.size == 0:
        return None
    i1 = np.searchsorted(tabs, st)
    if (i1 + 1 >= tabs.size).any():
        return None
    t1 = tabs[i1]
    t2 = tabs[i1 + 1]
    if (t2 >= en).any():
        return None
    nsep = np.searchsorted(tabs, en) - i1
    tlen = t2 - t1 - 1
    key = tlen * 65536 + buf[t1 + 6].astype(np.int64) * 256 + buf[t2 - 1]
    specs: list[tuple[bytes, int]] = [(tok, (2 * k + 1) if hb else (k + 1)) for tok, (_, k, hb) in _SENSOR_TYPES.items()]
    specs.append((_WAYPOINT, 2))
    claimed = np.zeros(body.size, dtype=bool)
    sel: dict[bytes, np.ndarray] = {}
    for tok, _nv in specs:
        cand = np.flatnonzero(key == len(tok) * 65536 + tok[5] * 256 + tok[-1])
        if cand.size:  # exact match: one row copy + memcmp per candidate line
            win = np.lib.stride_tricks.as_strided(buf, shape=(Lb - len(tok) + 1, len(tok)), strides=(1, 1))
            rows = np.ascontiguousarray(win[t1[cand] + 1]).view(f"S{len(tok)}").ravel()
            cand = cand[rows == tok]
        claimed[cand] = True
        sel[tok] = cand
    others = {}
    for tok in _OTHER_TYPES:  # counted only: the key (length, 2 bytes) is unique among known types
        cand = key == len(tok) * 65536 + tok[5] * 256 + tok[-1]
        c = int(cand.sum())
        if c:
            claimed |= cand
            others[tok.decode()] = c
    nunknown = int((~claimed).sum())
    want_idx = np.sort(np.concatenate([sel[t] for t, _ in specs]))
    if want_idx.size == 0:
        return None
    nv_line = np.zeros(body.size, dtype=np.int64)
    for t, nv in specs:
        nv_line[sel[t]] = nv
    nvw = nv_line[want_idx]
    if not (nsep[want_idx] == nvw + 1).all():
        return None
    tl = t1[want_idx] - st[want_idx]
    tl0 = int(tl[0])
    if not (tl == tl0).all() or tl0 == 0 or tl0 > 18:
        return None
    dig = buf[st[want_idx][:, None] + np.arange(tl0)[None, :]] - np.uint8(48)
    if not (dig < 10).all():
        return None
    t_ms = np.zeros(body.size, dtype=np.int64)
    t_ms[want_idx] = dig.astype(np.int64) @ (10 ** np.arange(tl0 - 1, -1, -1, dtype=np.int64))
    vs = (t2 + 1)[want_idx]
    ve = en[want_idx]
    joined = b"\n".join([data[a:b] for a, b in zip(vs.tolist(), ve.tolist(), strict=True)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        try:
            flat = np.fromstring(joined, dtype=np.float64, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    if flat.shape[0] != int(nvw.sum()):
        return None
    offs = np.concatenate(([0], np.cumsum(nvw)[:-1]))
    out: dict[bytes, np.ndarray] = {}
    for t, nv in specs:
        li = sel[t]
        if li.size == 0:
            continue
        pos = np.searchsorted(want_idx, li)
        rows = np.empty((li.size, nv + 1))
        rows[:, 0] = t_ms[li]
        rows[:, 1:] = flat[offs[pos][:, None] + np.arange(nv)[None, :]]
        out[t] = rows
    head_text = [data[a:b] for a, b in zip(starts[head].tolist(), ends[head].tolist(), strict=True)]
    return out, others, nunknown, head_text


def _checked_rows(data: bytes, path: str, rep: Report) -> tuple[dict[bytes, np.ndarray], dict[str, int], int, list[int], int]:
    """The thorough path: per-line field counts, truncated last line, bad fields named with their line."""
    L = split_lines(data, b"\t", path)
    buf = L.buf
    n = len(L)
    nonempty = L.ends > L.starts
    is_head = nonempty & (buf[np.minimum(L.starts, buf.shape[0] - 1)] == 35)
    head_idx = np.flatnonzero(is_head)
    body = np.flatnonzero(nonempty & ~is_head & (L.nsep >= 1))
    nmal = int((nonempty & ~is_head & (L.nsep < 1)).sum())
    smax = max(0, L.seps.shape[0] - 1)
    t1 = L.seps[np.minimum(L.first[body], smax)]
    has2 = L.nsep[body] >= 2
    t2 = np.where(has2, L.seps[np.minimum(L.first[body] + 1, smax)], L.ends[body])
    tlen = t2 - t1 - 1
    claimed = np.zeros(body.shape[0], dtype=bool)

    def select(token: bytes) -> np.ndarray:
        cand = np.flatnonzero(tlen == len(token))
        if cand.size == 0:
            return cand
        g = buf[(t1[cand] + 1)[:, None] + np.arange(len(token))[None, :]]
        hit = cand[(g == np.frombuffer(token, np.uint8)[None, :]).all(axis=1)]
        claimed[hit] = True
        return hit

    def lines_of(token: bytes, nvals: int) -> np.ndarray:
        what = token.decode()
        sel = select(token)
        want = nvals + 1  # separators: time|type|v1..vn
        ns = L.nsep[body[sel]]
        bad = ns != want
        if bad.any():
            b = int(np.flatnonzero(bad)[0])
            li = int(body[sel[b]])
            if li == n - 1 and not L.terminated and int(bad.sum()) == 1:
                rep.warn(f"{what}: dropped the truncated last line {li + 1}")
                sel = sel[~bad]
            else:
                raise rep.error(
                    f"expected {want + 1} tab-separated fields in a {what} line, found {int(ns[b]) + 1}",
                    line=li + 1,
                )
        return body[sel]

    specs = [(tok, 2 * k + 1 if hb else k + 1) for tok, (_, k, hb) in _SENSOR_TYPES.items()]
    specs.append((_WAYPOINT, 2))
    chosen = [lines_of(tok, nv) for tok, nv in specs]
    allidx = np.sort(np.concatenate(chosen))
    flat, offs = parse_lines(L, allidx, skip=(1,), what="sensor")
    out: dict[bytes, np.ndarray] = {}
    for (tok, nv), li in zip(specs, chosen, strict=True):
        if li.size:
            a = take(flat, offs, np.searchsorted(allidx, li), nv + 2)
            out[tok] = np.concatenate((a[:, :1], a[:, 2:]), axis=1)
    others = {}
    for token in _OTHER_TYPES:
        c = int(select(token).size)
        if c:
            others[token.decode()] = c
    nunknown = int((~claimed).sum())
    return out, others, nunknown, head_idx.tolist(), nmal


def read_microsoft(path: str | Path) -> Trace:
    """Read a Microsoft Indoor Location 2.0 trace.

    Parameters
    ----------
    path : the ``.txt`` file.

    Returns
    -------
    Trace
        Streams ``accelerometer``, ``gyroscope``, ``magnetometer``,
        ``rotation_vector`` and the three ``*_uncalibrated`` streams (with
        ``bias``), each with ``accuracy``; times in unix seconds. Truth: the
        waypoints, map metres (``x_m``, ``y_m``).

    Raises
    ------
    TraceError
        Empty file, no sensor line, a malformed sensor line (file:line,
        expected field count, found), a field that is not a number, or a
        unit check failure.
    """
    path = Path(path)
    rep = Report(str(path))
    data = path.read_bytes()
    if not data or (len(data) < 65536 and not data.strip()):
        raise rep.error("empty file: expected Microsoft Indoor Location lines '<unix_ms>\\tTYPE_...'")
    fast = _fast_rows(data, str(path))
    nmal = 0
    if fast is not None:
        rows, ignored, nunknown, head_text = fast
    else:
        rows, ignored, nunknown, head, nmal = _checked_rows(data, str(path), rep)
        L = split_lines(data, b"\t", str(path))
        head_text = [data[L.starts[i] : L.ends[i]] for i in head]
    extra = _header([h.decode("utf-8", "replace").rstrip("\r") for h in head_text], rep)
    if not rows:
        first = next((ln for ln in data[:4096].splitlines() if ln.strip() and not ln.startswith(b"#")), b"")
        raise rep.error(
            "expected sensor lines '<unix_ms>\\tTYPE_ACCELEROMETER\\t...', found none"
            + (f"; first data line: {first[:60].decode('utf-8', 'replace')!r}" if first else "")
        )
    sensors = {}
    truth = None
    for tok, (name, k, has_bias) in _SENSOR_TYPES.items():
        a = rows.get(tok)
        if a is None:
            continue
        t = a[:, 0] / 1000.0
        vals = a[:, 1 : 1 + k]
        bias = a[:, 1 + k : 1 + 2 * k] if has_bias else None
        sensors[name] = make_stream(name, t, vals, rep, bias=bias, accuracy=a[:, -1])
    wp = rows.get(_WAYPOINT)
    if wp is not None:
        ws = make_stream("waypoints", wp[:, 0] / 1000.0, wp[:, 1:3], rep)
        if ws is not None:
            truth = GroundTruth(t_s=ws.t_s, x_m=ws.values[:, 0], y_m=ws.values[:, 1])
    if ignored:
        extra["ignored_types"] = ", ".join(f"{k}: {v}" for k, v in ignored.items())
    if nunknown:
        rep.warn(f"ignored {nunknown} line{'s' * (nunknown != 1)} of unknown types")
    if nmal:
        rep.warn(f"ignored {nmal} line{'s' * (nmal != 1)} without a tab-separated type field")
    start = None
    st = extra.get("startTime")
    if st is not None:
        try:
            start = _dt.datetime.fromtimestamp(int(st) / 1000.0, tz=_dt.timezone.utc)
        except (ValueError, OverflowError, OSError):
            rep.warn(f"header startTime {st!r} is not unix milliseconds; start_utc unknown")
    if start is None and sensors:
        t0 = [s.t_s[0] for s in sensors.values() if s is not None and len(s)]
        if t0 and 0 < min(t0) < 4e9:
            start = _dt.datetime.fromtimestamp(min(t0), tz=_dt.timezone.utc)
    device = " ".join(x for x in (extra.get("Brand", ""), extra.get("Model", "")) if x)
    md = TraceMetadata(
        source_format="microsoft",
        path=str(path),
        device=device,
        start_utc=start,
        site=extra.get("SiteID", ""),
        floor_name=extra.get("FloorName", ""),
        extra=extra,
    )
    return finish(sensors, md, truth, rep)

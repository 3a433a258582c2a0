"""The project's own trace format, ``*.pdr.zip``: lossless, self-describing.

A zip archive (members in this order, fixed timestamps, so the same trace
always gives the same bytes)::

    metadata.json                 format name and version, every TraceMetadata
                                  field, the warnings, and per stream its file,
                                  columns, row count and the CRC-32 of its CSV
    <sensor>.csv                  one per stream, sorted by name:
                                  t_s,x_<unit>,y_<unit>,z_<unit>[,bias_x_<unit>,...][,accuracy]
    truth.csv                     t_s[,x_m,y_m][,lat_deg,lon_deg][,floor][,<series>...]
    events/<name>.csv             one column named <name> (e.g. step_t_s, stride_m)
    cache/<sensor>.npy            the same table as float64 (.npy, stored)

Units are in the column names (``SENSOR_UNITS``: ``mps2``, ``radps``, ``ut``,
``hpa``, ``deg``, ``1``); values with 1 column are named ``value_<unit>``,
3 columns ``x/y/z``, others ``c0..c<k-1>``. Floats are written with
``repr`` (the shortest text that reads back to the same double), so the
CSVs alone are a lossless copy that any tool can read.

The ``cache/*.npy`` members make reading fast (text parsing of a one-hour
100 Hz trace takes seconds, the binary copy a fraction of that). A cache is
used only when the CRC-32s its CSV and the cache itself had when written
(``crc32`` and ``cache_crc32`` in metadata.json) equal those of the members
now in the archive (read from the zip directory, no decompression; zipfile
checks the data against the directory as it reads); an edited CSV or cache
is passed over for the CSV, with a warning, and a cache written without
its own checksum is not used. ``write_trace(..., cache=False)`` writes the CSVs only.

Reading is bounded (:mod:`pdr.archive`): the members' declared sizes are
checked against the limits before any is inflated, a CSV is inflated into one
buffer the parser reads in place, and a cache is streamed into its array.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pdr.archive import CHUNK_BYTES, SafeZip
from pdr.errors import PdrInputError, TraceError
from pdr.io._lines import drop_truncated_last, parse_rows, split_lines
from pdr.io._validate import ZIP_ERRORS, Report, finish, make_stream
from pdr.trace import SENSOR_UNITS, GroundTruth, SensorStream, Trace, TraceMetadata

__all__ = ["write_trace", "read_native", "looks_like_native", "FORMAT_NAME", "FORMAT_VERSION"]

FORMAT_NAME = "pdr-trace"
FORMAT_VERSION = 1
_DATE = (1980, 1, 1, 0, 0, 0)
_TRUTH_FIELDS = ("x_m", "y_m", "lat_deg", "lon_deg", "floor")
#: Most value columns a stream may declare (the orientation's 7 is the widest written).
MAX_STREAM_COLUMNS = 64
#: Most rows a stream may declare (10⁹: 3 days at 4 kHz); a cache is also checked against its member's size.
MAX_STREAM_ROWS = 10**9


def looks_like_native(path: Path) -> bool:
    """True for a zip holding a pdr ``metadata.json``."""
    try:
        with zipfile.ZipFile(path) as z:
            if "metadata.json" not in z.namelist():
                return False
            with z.open("metadata.json") as f:  # the head only: never the whole of a member
                head = f.read(200)
    except (*ZIP_ERRORS, KeyError):
        return False
    return FORMAT_NAME.encode() in head


def _components(k: int) -> list[str]:
    if k == 1:
        return ["value"]
    if k == 2:
        return ["x", "y"]
    if k == 3:
        return ["x", "y", "z"]
    return [f"c{i}" for i in range(k)]


def stream_columns(s: SensorStream) -> list[str]:
    """CSV column names of a stream (units in the names)."""
    u = SENSOR_UNITS.get(s.name, "1")
    comp = _components(s.values.shape[1])
    cols = ["t_s"] + [f"{c}_{u}" for c in comp]
    if s.bias is not None:
        cols += [f"bias_{c}_{u}" for c in _components(s.bias.shape[1])]
    if s.accuracy is not None:
        cols.append("accuracy")
    return cols


def _csv_bytes(columns: list[str], table: list[np.ndarray]) -> bytes:
    text = [list(map(repr, np.asarray(c, dtype=np.float64).tolist())) for c in table]
    body = "\n".join(map(",".join, zip(*text, strict=True)))
    return (",".join(columns) + "\n" + body + ("\n" if body else "")).encode("ascii")


def _jsonable(v: Any) -> Any:
    if isinstance(v, (str, bool, int, float)) or v is None:
        return v
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    return str(v)


def _info(name: str, level: int | None) -> zipfile.ZipInfo:
    zi = zipfile.ZipInfo(name, date_time=_DATE)
    zi.compress_type = zipfile.ZIP_DEFLATED if level is not None else zipfile.ZIP_STORED
    zi.create_system = 3
    zi.external_attr = 0o644 << 16
    return zi


def write_trace(trace: Trace, path: str | Path, cache: bool = True, level: int = 1) -> Path:
    """Write a trace as ``*.pdr.zip`` (see the module docstring for the layout).

    Parameters
    ----------
    trace : the trace.
    path : output file; ``.pdr.zip`` is appended when the name lacks it.
    cache : also store a binary float64 copy of each stream for fast reading.
    level : zlib level of the CSV members (0-9).

    Returns
    -------
    Path of the written file. Same trace -> same bytes.
    """
    path = Path(path)
    if not path.name.endswith(".pdr.zip"):
        path = path.with_name(path.name + ".pdr.zip")
    md = trace.metadata
    meta: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "metadata": {
            "source_format": md.source_format,
            "path": md.path,
            "device": md.device,
            "start_utc": md.start_utc.isoformat() if md.start_utc else None,
            "lat_deg": md.lat_deg,
            "lon_deg": md.lon_deg,
            "alt_m": md.alt_m,
            "site": md.site,
            "floor_name": md.floor_name,
            "extra": _jsonable(dict(md.extra)),
        },
        "warnings": list(trace.warnings),
        "streams": {},
    }
    members: list[tuple[str, bytes, int | None]] = []
    caches: list[tuple[str, bytes, int | None]] = []
    for name in sorted(trace.sensors):
        s = trace.sensors[name]
        cols = stream_columns(s)
        table = [s.t_s] + list(s.values.T)
        if s.bias is not None:
            table += list(s.bias.T)
        if s.accuracy is not None:
            table.append(s.accuracy)
        raw = _csv_bytes(cols, table)
        fname = f"{name}.csv"
        entry: dict[str, Any] = {
            "file": fname,
            "columns": cols,
            "rows": len(s),
            "k": int(s.values.shape[1]),
            "bias": s.bias is not None,
            "accuracy": s.accuracy is not None,
            "crc32": zlib.crc32(raw),
        }
        members.append((fname, raw, level))
        if cache:
            bio = io.BytesIO()
            np.save(bio, np.ascontiguousarray(np.column_stack(table) if len(s) else np.zeros((0, len(cols)))))
            entry["cache"] = f"cache/{name}.npy"
            entry["cache_crc32"] = zlib.crc32(bio.getvalue())
            caches.append((entry["cache"], bio.getvalue(), None))
        meta["streams"][name] = entry
    tr = trace.truth
    if tr is not None:
        cols, table = ["t_s"], [tr.t_s]
        for f in _TRUTH_FIELDS:
            v = getattr(tr, f)
            if v is not None:
                cols.append(f)
                table.append(v)
        for k in sorted(tr.series):
            cols.append(k)
            table.append(tr.series[k])
        members.append(("truth.csv", _csv_bytes(cols, table), level))
        ev = {}
        for k in sorted(tr.events):
            ev[k] = f"events/{k}.csv"
            members.append((ev[k], _csv_bytes([k], [tr.events[k]]), level))
        meta["truth"] = {"file": "truth.csv", "columns": cols, "series": sorted(tr.series), "events": ev}
    mj = json.dumps(meta, indent=1, sort_keys=True, ensure_ascii=False).encode("utf-8")
    with zipfile.ZipFile(path, "w") as z:
        for name, raw, lv in [("metadata.json", mj, level)] + members + caches:
            z.writestr(_info(name, lv), raw, compresslevel=lv)
    return path


def _count(e: Mapping[str, Any], key: str, lo: int, hi: int, where: str) -> int:
    """``e[key]`` as an int in ``[lo, hi]``, checked before anything is sized by it."""
    v = e[key]
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        shown = repr(v) if len(repr(v)) <= 40 else repr(v)[:40] + "..."
        raise TraceError(f"{where}: expected {key!r} an integer from {lo} to {hi}, found {shown}")
    return v


def _read_npy(z: SafeZip, member: str, shape: tuple[int, int]) -> np.ndarray | None:
    """A cache member as a float64 array of ``shape``, streamed into it (one copy); None when it differs.

    The ``.npy`` header is read first: an array that is not float64 of ``shape``, or that needs
    more bytes than the member declares, is not allocated (the CSV is read instead).
    """
    fmt = np.lib.format
    with z.open(member) as f:
        version = fmt.read_magic(f)
        header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
        got, fortran, dtype = header(f)
        count = 1
        for d in got:  # Python ints: a claimed (10**12, 4) cannot overflow into a small count
            count *= int(d)
        if tuple(got) != shape or dtype != np.float64 or count * 8 > z.getinfo(member).file_size:
            return None
        flat = np.empty(count, dtype=np.float64)
        view = memoryview(flat).cast("B")
        pos = 0
        while pos < len(view):
            k = f.readinto(view[pos : pos + CHUNK_BYTES])
            if k == 0:
                raise TraceError(f"{z.path}: {member}: expected {count} float64 values, found a shorter member")
            pos += k
        view.release()
        f.read(1)  # to the end, where zipfile checks the CRC
    return flat.reshape(shape, order="F" if fortran else "C")


def _read_csv(z: SafeZip, member: str, rep: Report, where: str) -> tuple[list[str], np.ndarray]:
    try:
        data = z.read(member)
    except KeyError:
        raise rep.error(f"expected a member {member!r} in the archive, found none") from None
    L = split_lines(data, b",", where)
    nonempty = np.flatnonzero(L.ends > L.starts)
    if nonempty.size == 0:
        raise rep.error("empty CSV: expected a header line", path=where)
    h = int(nonempty[0])
    cols = data[L.starts[h] : L.ends[h]].decode("utf-8", "replace").split(",")
    rows = nonempty[1:]
    ns = L.nsep[rows]
    bad = ns != len(cols) - 1
    rows = drop_truncated_last(
        L,
        rows,
        bad,
        rep,
        member,
        lambda b: rep.error(
            f"expected {len(cols)} comma-separated fields ({','.join(cols)}), found {int(ns[b]) + 1}",
            line=int(rows[b]) + 1,
            path=where,
        ),
    )
    if rows.size == 0:
        return cols, np.zeros((0, len(cols)))
    return cols, parse_rows(L, rows, what=member)


def _expect_columns(found: list[str], expected: list[str], where: str) -> None:
    if found != expected:
        raise TraceError(f"{where}: expected columns {','.join(expected)}, found {','.join(found)}")


def read_native(path: str | Path) -> Trace:
    """Read a ``*.pdr.zip`` written by :func:`write_trace`.

    Raises
    ------
    TraceError
        Not a zip, no/invalid metadata.json, a missing member, columns or
        units that differ from metadata.json, a malformed CSV line (member,
        line, expected, found); an archive over the limits of
        :mod:`pdr.archive` (inflated size, inflation ratio, member count: the
        message names the member, the limit and the environment variable that
        raises it), refused before it is inflated.
    """
    path = Path(path)
    rep = Report(str(path))
    try:
        z = SafeZip(path, TraceError)
    except PdrInputError:  # over a limit, a bad PDR_MAX_* variable (ValueErrors, like some zipfile errors)
        raise
    except ZIP_ERRORS as e:
        raise rep.error(f"expected a zip archive (*.pdr.zip), found: {e}") from None
    with z:
        z.check(z.names())  # the own format: every member is read (a CSV or its cache)
        try:
            meta = json.loads(z.read("metadata.json").decode("utf-8"))
        except TraceError:
            raise
        except KeyError:
            raise rep.error("expected a member 'metadata.json', found none") from None
        except (ValueError, UnicodeDecodeError, zipfile.BadZipFile, zlib.error) as e:
            raise rep.error(f"metadata.json: expected JSON, found an error: {e}") from None
        except RecursionError:
            raise rep.error("metadata.json: expected JSON, found arrays or objects nested too deep to read") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
            raise rep.error(f"metadata.json: expected format {FORMAT_NAME!r}, found {meta.get('format')!r}"
                            if isinstance(meta, dict) else "metadata.json: expected a JSON object")
        if not isinstance(meta.get("version"), int) or meta["version"] > FORMAT_VERSION:
            raise rep.error(f"metadata.json: expected version <= {FORMAT_VERSION}, found {meta.get('version')!r}")
        try:
            return _read_members(z, meta, path, rep)
        except (KeyError, TypeError, AttributeError, ValueError, OverflowError, zipfile.BadZipFile, zlib.error,
                EOFError) as e:
            if isinstance(e, TraceError):
                raise
            raise rep.error(f"expected a consistent pdr trace archive, found {type(e).__name__}: {e}") from None


def _read_members(z: SafeZip, meta: dict[str, Any], path: Path, rep: Report) -> Trace:
    stored_warnings = [str(w) for w in meta.get("warnings", [])]
    names = set(z.names())
    sensors: dict[str, SensorStream | None] = {}
    for name, e in sorted(meta.get("streams", {}).items()):
        where = f"{path}!{e['file']}"
        mwhere = f"{path}: metadata.json stream {name!r}"
        if e["file"] not in names:
            raise rep.error(f"metadata.json stream {name!r}: expected a member {e['file']!r} in the archive, found none")
        csv_size = z.getinfo(e["file"]).file_size
        # every column name is at least 1 character and a comma: k is bounded by the CSV's header
        k = _count(e, "k", 1, min(MAX_STREAM_COLUMNS, max(1, csv_size // 2)), f"{mwhere} ({e['file']}, {csv_size} bytes)")
        rows = _count(e, "rows", 0, MAX_STREAM_ROWS, mwhere)
        crc = _count(e, "crc32", 0, 2**32 - 1, mwhere)
        cols = e["columns"]
        if not isinstance(cols, list) or len(cols) > 2 * k + 2:
            raise TraceError(f"{mwhere}: expected a list of at most {2 * k + 2} column names, found {type(cols).__name__}"
                             + (f" of {len(cols)}" if isinstance(cols, list) else ""))
        cols = [str(c) for c in cols]
        expected = stream_columns(
            SensorStream(name, np.zeros(0), np.zeros((0, k)),
                         bias=np.zeros((0, k)) if e.get("bias") else None,
                         accuracy=np.zeros(0) if e.get("accuracy") else None)
        )
        _expect_columns(cols, expected, f"{path}: metadata.json stream {name!r}")
        table = None
        cm = e.get("cache")
        if cm and cm in names and e["file"] in names:
            cache_crc = e.get("cache_crc32")
            if z.getinfo(e["file"]).CRC != crc:
                rep.warn(f"{e['file']}: changed since written; read from the CSV, not the binary cache")
            elif cache_crc is None:
                pass  # written before caches carried their own checksum: the CSV is read
            elif z.getinfo(cm).CRC != _count(e, "cache_crc32", 0, 2**32 - 1, mwhere):
                rep.warn(f"{cm}: changed since written (its CRC-32 differs from metadata.json); "
                         f"read from {e['file']}, not the binary cache")
            else:
                table = _read_npy(z, cm, (rows, len(cols)))
        if table is None:
            found, table = _read_csv(z, e["file"], rep, where)
            _expect_columns(found, expected, where)
        nb = k if e.get("bias") else 0
        vals = table[:, 1 : 1 + k]
        bias = table[:, 1 + k : 1 + k + nb] if nb else None
        acc = table[:, 1 + k + nb] if e.get("accuracy") else None
        sensors[name] = make_stream(name, table[:, 0], vals, rep, bias=bias, accuracy=acc)
    truth = None
    tm = meta.get("truth")
    if tm:
        where = f"{path}!{tm['file']}"
        found, table = _read_csv(z, tm["file"], rep, where)
        _expect_columns(found, list(tm["columns"]), where)
        col = {c: table[:, i] for i, c in enumerate(found)}
        events = {}
        for ev, member in tm.get("events", {}).items():
            f2, t2 = _read_csv(z, member, rep, f"{path}!{member}")
            _expect_columns(f2, [ev], f"{path}!{member}")
            events[ev] = t2[:, 0]
        truth = GroundTruth(
            t_s=col["t_s"],
            **{f: col.get(f) for f in _TRUTH_FIELDS},
            series={s: col[s] for s in tm.get("series", [])},
            events=events,
        )
    m = meta.get("metadata", {})
    st = m.get("start_utc")
    start = _dt.datetime.fromisoformat(st) if st else None
    if start is not None and start.tzinfo is None:
        start = start.replace(tzinfo=_dt.timezone.utc)
    md = TraceMetadata(
        source_format=m.get("source_format", ""),
        path=str(path),  # the file read (error messages name it), not where it was first recorded
        device=m.get("device", ""),
        start_utc=start,
        lat_deg=m.get("lat_deg"),
        lon_deg=m.get("lon_deg"),
        alt_m=m.get("alt_m"),
        site=m.get("site", ""),
        floor_name=m.get("floor_name", ""),
        extra=m.get("extra", {}),
    )
    new = [w for w in rep.warnings if w not in stored_warnings]
    rep.warnings = stored_warnings + new
    return finish(sensors, md, truth, rep)

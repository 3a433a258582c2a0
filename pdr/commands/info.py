"""``pdr info TRACE...``: what a recording holds — sensors, rates, duration, truth, metadata, warnings.

Recordings are files, folders (searched recursively) or globs; several print a table each (a
recording that cannot be read is listed at the end, the others go on). ``--json`` prints :meth:`pdr.trace.Trace.summary` plus the reading details
(``read``: the file read, the format detected or forced, the time taken).
It is strict JSON: a value that is not a finite number (NaN, ±Infinity, in
the metadata or anywhere else) is written as ``null``. One recording gives one object, several
a list of them.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

HELP = "what a recording holds (sensors, rates, duration, ground truth, metadata, warnings)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr info``."""
    parser.add_argument("traces", nargs="+", metavar="TRACE_OR_DIR", help="recordings (files, folders searched "
                        "recursively, or globs): Microsoft .txt, IPIN logfile, Sensor Logger "
                        "folder/.zip, Oxford .csv or a pdr *.pdr.zip")
    from pdr.commands._inputs import add_format_argument

    add_format_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def render(report: dict[str, Any]) -> str:
    """The human-readable table of a report (``Trace.summary()`` + ``read``)."""
    out = []
    rd = report.get("read", {})
    out.append(f"trace     {rd.get('file', report.get('path'))}")
    fmt = report.get("format") or "-"
    out.append(f"format    {fmt}" + (f" (read as {rd['as']})" if rd.get("as") and rd["as"] != fmt else ""))
    out.append(f"device    {report.get('device') or '-'}")
    out.append(f"start     {report.get('start_utc') or 'unknown'}")
    pl = report.get("place")
    out.append("place     " + (f"lat {pl['lat_deg']:.6f}, lon {pl['lon_deg']:.6f}" + (
        f", alt {pl['alt_m']:.1f} m" if pl.get("alt_m") is not None else "") if pl else "unknown"))
    if report.get("site") or report.get("floor"):
        out.append(f"site      {report.get('site') or '-'}  floor {report.get('floor') or '-'}")
    out.append(f"duration  {report.get('duration_s', 0):.3f} s")
    out.append("")
    rows = [("sensor", "samples", "rate_hz", "duration_s", "cols", "os_bias")]
    for name, s in report["sensors"].items():
        rows.append((name, str(s["samples"]), _fmt(s["rate_hz"]), f"{s['duration_s']:.3f}", str(s["columns"]),
                     "yes" if s["has_os_bias"] else ""))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        out.append("  ".join(c.ljust(w[i]) if i == 0 else c.rjust(w[i]) for i, c in enumerate(r)).rstrip())
    out.append("")
    tr = report.get("truth")
    if tr:
        line = f"truth     {tr['points']} points ({tr['kind']})"
        if tr["floors"]:
            line += ", floors " + ", ".join(_fmt(f) for f in tr["floors"])
        if tr["series"]:
            line += ", series " + ", ".join(tr["series"])
        if tr["events"]:
            line += ", events " + ", ".join(f"{k} ({v})" for k, v in tr["events"].items())
        out.append(line)
    else:
        out.append("truth     none")
    extra = report.get("extra") or {}
    if extra:
        out.append("metadata")
        for k, v in extra.items():
            s = _fmt(v) if k != "map_geojson" else f"(the plan walked on, carried inside: {len(str(v))} characters)"
            out.append(f"  {k}: {s if len(s) <= 100 else s[:97] + '...'}")
    warns = report.get("warnings") or []
    out.append(f"warnings  {len(warns)}" if warns else "warnings  none")
    for wmsg in warns:
        out.append(f"  - {wmsg}")
    return "\n".join(out)


def report_of(path: str, fmt: str | None) -> tuple[Any, dict[str, Any]]:
    """Read one recording; its trace and its summary (``Trace.summary()`` + how it was read)."""
    import time

    from pdr.io import detect_format, read_trace

    t0 = time.perf_counter()
    fmt = fmt or detect_format(path)
    trace = read_trace(path, format=fmt)
    dt = time.perf_counter() - t0
    report = trace.summary()
    report["read"] = {"file": str(path), "as": fmt, "seconds": round(dt, 4)}
    if trace.truth is not None and len(trace.truth):
        report["truth"]["t_first_s"] = float(trace.truth.t_s[0])
        report["truth"]["t_last_s"] = float(trace.truth.t_s[-1])
    return trace, report


def run(args: argparse.Namespace) -> int:
    """Read each recording and print its summary: a table each, or JSON (an object; a list for several)."""
    from pdr.commands._common import dumps_json, report_trace
    from pdr.commands._inputs import each_recording, expand_recording_paths

    paths = expand_recording_paths(args.traces)
    reports: list[dict[str, Any]] = []

    def one(i: int, path: str) -> None:
        trace, report = report_of(path, args.format)
        if args.json:
            report_trace(trace, str(path))  # the table lists them; JSON is not read by eye
            reports.append(report)
        else:
            from pdr.safe_text import printable

            sys.stdout.write(("\n" if i else "") + printable(render(report), newlines=False) + "\n")

    code = each_recording(paths, one, "read")
    if args.json and reports:
        body = reports[0] if len(paths) == 1 else reports
        sys.stdout.write(dumps_json(body, ensure_ascii=False, indent=1) + "\n")
    return code

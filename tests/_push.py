"""Sensor Logger push messages from a recording: an export's raw CSVs, or a simulated walk.

What the app would have posted: one message per ``batch_s`` of sample time, every sensor's
samples of that batch, ``time`` in UTC ns, values as the app writes them (its own frame and units:
the server converts, as the file reader does).
"""

from __future__ import annotations

import csv
import io
import zipfile
from pathlib import Path

import numpy as np

from pdr.io.sensorlogger import SENSORS

#: A simulated walk's clock starts at 0 s; pushed as unix time from here (2024-05-01 10:00 UTC).
SIM_EPOCH_S = 1714557600.0


def _csv_tables(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """The three-axis CSVs of an export (folder or zip) by file name, as columns."""
    files: dict[str, str] = {}
    if path.is_dir():
        files = {p.name: p.read_text() for p in path.iterdir() if p.suffix == ".csv"}
    else:
        with zipfile.ZipFile(path) as z:
            files = {Path(n).name: z.read(n).decode() for n in z.namelist() if n.endswith(".csv")}
    out = {}
    wanted = {s.file for s in SENSORS}
    for name, text in files.items():
        if name not in wanted:
            continue
        rows = list(csv.reader(io.StringIO(text)))
        head = rows[0]
        cols = {c: [r[i] for r in rows[1:] if len(r) == len(head)] for i, c in enumerate(head)}
        out[name] = {"time": np.array([int(v) for v in cols["time"]], dtype=np.int64),
                     **{k: np.array(cols[k], dtype=np.float64) for k in "xyz"}}
    return out


def entries_from_export(path: str | Path) -> list[dict]:
    """Every payload entry of a Sensor Logger export's three-axis sensors, in time order."""
    by_file = {s.file: s.name for s in SENSORS}
    out = []
    for fname, tab in _csv_tables(Path(path)).items():
        name = by_file[fname]
        for t, x, y, z in zip(tab["time"].tolist(), tab["x"].tolist(), tab["y"].tolist(), tab["z"].tolist(),
                              strict=True):
            out.append({"name": name, "time": t, "values": {"x": x, "y": y, "z": z}})
    out.sort(key=lambda e: e["time"])
    return out


def entries_from_trace(trace, streams: dict[str, str] | None = None, epoch_s: float | None = None) -> list[dict]:  # noqa: ANN001
    """Payload entries of an Android-convention trace: ``streams`` maps trace stream -> push name.

    ``epoch_s`` is added to the trace's clock (default :data:`SIM_EPOCH_S` for a clock from 0, none for
    one in unix seconds already).
    """
    streams = streams or {"accelerometer": "totalacceleration", "gyroscope": "gyroscope",
                          "magnetometer": "magnetometer"}
    out = []
    for stream, name in streams.items():
        s = trace[stream]
        off = epoch_s if epoch_s is not None else (SIM_EPOCH_S if s.t_s[0] < 1e8 else 0.0)
        ns = np.round((s.t_s + off) * 1e9).astype(np.int64)
        for t, (x, y, z) in zip(ns.tolist(), s.values[:, :3].tolist(), strict=True):
            out.append({"name": name, "time": t, "values": {"x": x, "y": y, "z": z}})
    out.sort(key=lambda e: e["time"])
    return out


def messages(entries: list[dict], batch_s: float, session_id: str = "s1", device_id: str = "phone-1") -> list[dict]:
    """Entries cut into push messages of ``batch_s`` of sample time, ``messageId`` from 0."""
    if not entries:
        return []
    t0 = entries[0]["time"]
    k = [int((e["time"] - t0) // int(batch_s * 1e9)) for e in entries]
    out: list[dict] = []
    cur = None
    for e, ki in zip(entries, k, strict=True):
        if cur is None or ki != cur[0]:
            cur = (ki, [])
            out.append({"messageId": len(out), "sessionId": session_id, "deviceId": device_id, "payload": cur[1]})
        cur[1].append(e)
    return out


def shuffled(msgs: list[dict], rng: np.random.Generator, swap_fraction: float = 0.2) -> list[dict]:
    """The messages with neighbours swapped (arrival out of order within a message or two)."""
    out = list(msgs)
    for i in range(len(out) - 1):
        if rng.random() < swap_fraction:
            out[i], out[i + 1] = out[i + 1], out[i]
    return out


def serve_in_process(msgs: list[dict], config, folder: Path):  # noqa: ANN001, ANN201
    """The messages through ``parse_push`` + one :class:`~pdr.serve.session.Session` (no HTTP), recorded.

    Returns the ended session and its recording's path (in ``folder``).
    """
    import json

    from pdr.serve.push import parse_push
    from pdr.serve.record import Recorder
    from pdr.serve.session import Session

    rec = Recorder(Path(folder) / "served.pdr.zip", {"device": "test"})
    s = Session("x", "d", "s", config.recipe, config.pipeline, profile=config.profile, start_xy_m=config.start_xy_m,
                limits=config.limits, recorder=rec, plan=config.plan,
                match=config.pipeline.match if (config.match and config.plan is not None) else None,
                start_known=config.start_known)
    for m in msgs:
        s.accept(parse_push(json.dumps(m).encode()))
    s.flush()
    return s, rec.close()


def compare_with_track(session, recording: Path, out: Path, *extra: str) -> dict:  # noqa: ANN001
    """The served track against ``pdr track --causal-heading --carry hand`` on its recording.

    Returns the step counts, how many served steps have a batch step within 0.1 s, the largest
    time difference of those, and the largest position difference over the common steps (m).
    """
    import json

    from pdr.cli import main

    assert main(["track", str(recording), "--causal-heading", "--carry", "hand", "--out", str(out), *extra]) == 0
    ref = json.loads(out.read_text())["steps"]
    rt = np.array([r["t_s"] for r in ref])
    rxy = np.array([[r["x_m"], r["y_m"]] for r in ref]).reshape(-1, 2)
    st = np.array(session.step_times_s)
    xy = np.array(session.track[1:]).reshape(-1, 2)
    dt = np.array([np.abs(rt - t).min() for t in st]) if len(rt) and len(st) else np.zeros(0)
    n = min(len(xy), len(rxy))
    d = np.hypot(*(xy[:n] - rxy[:n]).T) if n else np.zeros(0)
    return {"served": len(st), "batch": len(rt), "matched": int((dt < 0.1).sum()),
            "max_dt_s": float(dt[dt < 0.1].max()) if (dt < 0.1).any() else 0.0,
            "max_dxy_m": float(d.max()) if n else 0.0, "median_dxy_m": float(np.median(d)) if n else 0.0}

"""``pdr serve --record``: every accepted sample of a session written as a ``*.pdr.zip`` (:mod:`pdr.io.native`).

A zip cannot grow a member in place, and rewriting it every second costs the whole session each
time. So a session's samples are appended, as they are accepted, to one CSV a stream in a folder
beside the recording (``FILE-<session>.pdr.zip.part/``: ``<stream>.csv`` rows ``t_s,x,y,z`` written
with ``repr``, lossless, and ``metadata.json``), handed to the operating system at least once a
second (:meth:`Recorder.flush`, a buffered write and ``flush``: a killed server loses at most that
last second; a power cut what the OS had not written). When the session ends (idle expiry, the
server stopping) the folder is assembled into the recording with :func:`pdr.io.native.write_trace`
(written beside and renamed into place) and removed. A folder left by a killed server is assembled
by :func:`recover` (``pdr serve`` does it at start for the ``--record`` name it is given).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Recorder", "recover", "part_folder", "recording_path"]

_PART = ".part"


def _stem(base: Path) -> str:
    return base.name[:-len(".pdr.zip")] if base.name.endswith(".pdr.zip") else base.name


def recording_path(base: str | Path, sid: str) -> Path:
    """The recording of session ``sid`` for ``--record base``: ``NAME-<sid>.pdr.zip`` beside it.

    When that recording or its part folder is already there (the same phone session back after its
    idle expiry, or after a restart), ``NAME-<sid>-2.pdr.zip``, ``-3``...: an earlier recording is
    never overwritten.
    """
    base = Path(base)
    name, n = _stem(base), 1
    while True:
        path = base.with_name(f"{name}-{sid}.pdr.zip" if n == 1 else f"{name}-{sid}-{n}.pdr.zip")
        if not path.exists() and not part_folder(path).exists():
            return path
        n += 1


def part_folder(recording: str | Path) -> Path:
    """The folder a recording's samples are appended to until it is assembled."""
    recording = Path(recording)
    return recording.with_name(recording.name + _PART)


class Recorder:
    """The appended samples of one session (module docstring).

    Parameters
    ----------
    path : str or Path
        The recording to assemble (``*.pdr.zip``).
    metadata : dict
        ``device``, ``lat_deg``, ``lon_deg`` and ``extra`` of the recording's
        :class:`~pdr.trace.TraceMetadata` (the start is the first sample's time).
    """

    def __init__(self, path: str | Path, metadata: dict) -> None:
        self.path = Path(path)
        self.folder = part_folder(self.path)
        self.metadata = dict(metadata)
        self._files: dict[str, Any] = {}
        self._pending: dict[str, list[np.ndarray]] = {}
        self.rows = 0

    def start(self, when_utc: _dt.datetime | None) -> None:
        """The session's first sample: the folder and its metadata."""
        self.folder.mkdir(parents=True, exist_ok=True)
        self.metadata["start_utc"] = None if when_utc is None else when_utc.isoformat()
        tmp = self.folder / "metadata.json.tmp"
        tmp.write_text(json.dumps(self.metadata), encoding="utf-8")
        os.replace(tmp, self.folder / "metadata.json")

    def append(self, stream: str, t_s: np.ndarray, values: np.ndarray) -> None:
        """Accepted samples of one stream (kept until the next :meth:`flush`)."""
        self._pending.setdefault(stream, []).append(np.column_stack([t_s, values]))

    def flush(self) -> None:
        """The samples appended so far into the folder's CSVs, handed to the OS."""
        for stream, parts in self._pending.items():
            if not parts:
                continue
            f = self._files.get(stream)
            if f is None:
                p = self.folder / f"{stream}.csv"
                f = self._files[stream] = open(p, "a", encoding="ascii")  # noqa: SIM115 (kept open, closed in close())
            rows = np.vstack(parts)
            f.write("".join(f"{t!r},{x!r},{y!r},{z!r}\n" for t, x, y, z in rows.tolist()))
            f.flush()
            self.rows += len(rows)
            parts.clear()

    def close(self) -> Path | None:
        """Flush, assemble the recording, remove the folder; the recording's path (None: no sample came)."""
        self.flush()
        for f in self._files.values():
            f.close()
        self._files.clear()
        if not self.folder.exists():
            return None
        return assemble(self.folder, self.path)


def _read_part(folder: Path) -> Any:
    """The trace a part folder holds."""
    from pdr.trace import SensorStream, Trace, TraceMetadata

    meta = json.loads((folder / "metadata.json").read_text(encoding="utf-8"))
    sensors = {}
    for p in sorted(folder.glob("*.csv")):
        text = p.read_text(encoding="ascii")
        text = text[:text.rfind("\n") + 1]  # a torn last line (a kill mid-write) left out
        a = np.fromstring(text.replace("\n", ","), sep=",") if text else np.zeros(0)
        if a.size < 4 or a.size % 4:
            continue
        a = a.reshape(-1, 4)
        sensors[p.stem] = SensorStream(p.stem, a[:, 0], a[:, 1:])
    start = meta.get("start_utc")
    md = TraceMetadata(source_format="pdr-serve", path=str(folder), device=meta.get("device", ""),
                       start_utc=None if start is None else _dt.datetime.fromisoformat(start),
                       lat_deg=meta.get("lat_deg"), lon_deg=meta.get("lon_deg"), extra=meta.get("extra", {}))
    return Trace(sensors, md)


def assemble(folder: Path, path: Path) -> Path | None:
    """A part folder into its recording (written beside, renamed into place), the folder removed."""
    from pdr.io.native import write_trace

    if not (folder / "metadata.json").exists():
        shutil.rmtree(folder, ignore_errors=True)
        return None
    trace = _read_part(folder)
    if not trace.sensors:
        shutil.rmtree(folder, ignore_errors=True)
        return None
    tmp = path.with_name(path.name[:-len(".pdr.zip")] + ".tmp.pdr.zip")
    write_trace(trace, tmp)
    os.replace(tmp, path)
    shutil.rmtree(folder, ignore_errors=True)
    return path


def recover(base: str | Path) -> list[Path]:
    """Assemble the part folders a killed server left for ``--record base``; the recordings written."""
    base = Path(base)
    # this name's folders only: NAME-<12 hex>[-n].pdr.zip.part (not those of --record NAME-other.pdr.zip)
    mine = re.compile(re.escape(_stem(base)) + r"-[0-9a-f]{12}(?:-[0-9]+)?\.pdr\.zip" + re.escape(_PART))
    done = []
    for folder in sorted(base.parent.iterdir() if base.parent.is_dir() else ()):
        if mine.fullmatch(folder.name) and folder.is_dir():
            out = assemble(folder, folder.with_name(folder.name[:-len(_PART)]))
            if out is not None:
                done.append(out)
    return done

"""What the commands' TRACE arguments name: files, folders of recordings (searched recursively) and globs.

One rule for every command that takes recordings (``info``, ``track``, ``calibrate``, ``evaluate``,
``profile``, ``replay``, ``study``): a path that is a recording is itself (a Sensor Logger export is a folder that is one
recording); a folder that is not is searched recursively for recordings (hidden entries skipped,
a Sensor Logger folder's own CSV files not counted twice); an argument that names no path and
holds ``*``, ``?`` or ``[`` is a glob (``**`` recursive), expanded in sorted order, each match by
the same rule. A folder or glob that yields nothing is an error naming it.
"""

from __future__ import annotations

import glob
from pathlib import Path

from pdr.errors import ConfigError

__all__ = ["expand_recordings", "expand_recording_paths", "add_format_argument", "FORMAT_MEANINGS",
           "output_names", "outputs_for", "make_parent", "each_recording", "choices_help", "STRIDE_MODEL_MEANINGS",
           "HEADING_MEANINGS", "MAGNETOMETER_MEANINGS", "CARRY_MEANINGS", "CALIBRATION_METHOD_MEANINGS"]

#: ``--format``: each recording format pdr reads, and what it is
FORMAT_MEANINGS = {
    "microsoft": "Microsoft Indoor Location Competition 2.0 path file (.txt)",
    "ipin": "IPIN competition logfile (.txt)",
    "sensorlogger": "Sensor Logger export (a folder of CSV files, or its .zip)",
    "pdr": "pdr's own recording (*.pdr.zip)",
    "oxford": "Oxford step counter recording (.csv)",
}


#: ``--stride-model`` / ``pdr profile --model``: each stride model (pdr/motion/stride.py)
STRIDE_MODEL_MEANINGS = {
    "constant": "one length for every step (c_m)",
    "weinberg": "K (a_max - a_min)^(1/4) of the step's vertical acceleration",
    "kim": "K (mean |a|)^(1/3) over the step",
    "frequency": "a f + b of the step frequency f",
}
#: ``--heading``: the built-in heading sources (a registered one is listed as such)
HEADING_MEANINGS = {
    "auto": "the first of fusion, compass, gyro, os whose streams the recording has",
    "fusion": "gyroscope and calibrated compass in one filter (pdr's heading)",
    "compass": "the tilt-compensated calibrated magnetometer alone",
    "gyro": "the gyroscope alone, from --initial-heading (else 0: a heading relative to the start)",
    "os": "the phone's own rotation vector",
    "os-fused": "the phone's rotation vector, its north learned against fusion",
}
#: ``--magnetometer``: which magnetometer stream
MAGNETOMETER_MEANINGS = {
    "auto": "with --calibration the raw stream, else the phone's calibrated one when there is one, else the "
            "raw one less the phone's bias estimate",
    "os": "the phone's own calibrated stream",
    "raw": "the uncalibrated stream, with --calibration or refined while walking",
}
#: ``--carry``: how the phone is carried
CARRY_MEANINGS = {
    "auto": "detected from the motion",
    "hand": "held in front, screen up (texting)",
    "pocket": "in a trouser pocket, swinging with the leg",
}
#: ``pdr calibrate --method`` (docs/calibration.md has the equations)
CALIBRATION_METHOD_MEANINGS = {
    "none": "no correction",
    "os": "the phone's own bias estimate",
    "paper-hard-iron": "the paper's eqs. 3-4, (max + min)/2 of x, y",
    "paper-hv": "the paper's pipeline (a): hard iron, tilt, then the soft-iron ellipse of the horizontal vector",
    "paper-sensor": "the paper's pipeline (b): hard iron and the soft-iron ellipse on x, y",
    "conic2d": "least-squares ellipse of the horizontal vector (a flat turn)",
    "sphere": "4-parameter sphere (a tumble)",
    "ellipsoid": "full hard and soft iron (a 3-D tumble)",
    "gyro-hard-iron": "hard iron and gyro scale from how the field turns with the gyroscope",
    "auto": "gyro-hard-iron when it passes its checks, else ellipsoid, sphere or conic2d by the coverage seen",
}


def choices_help(lead: str, meanings: dict[str, str], choices=None, default: str | None = None) -> str:  # noqa: ANN001
    """An option's help that says what each choice means: ``"LEAD: a: ...; b (default): ..."``."""
    names = list(meanings) if choices is None else list(choices)
    parts = [f"{c}{' (default)' if c == default else ''}: {meanings.get(c, 'registered')}" for c in names]
    return f"{lead}: " + "; ".join(parts)


def add_format_argument(p) -> None:  # noqa: ANN001
    """``--format NAME``: the recordings' format, skipping detection (the choices listed with their meaning)."""
    p.add_argument("--format", choices=tuple(FORMAT_MEANINGS), metavar="FORMAT",
                   help="the recordings' format, skipping detection: "
                        + "; ".join(f"{k}: {v}" for k, v in FORMAT_MEANINGS.items()))

_GLOB_CHARS = ("*", "?", "[")


def expand_recordings(args: list[str]) -> list[tuple[str, str]]:
    """(path, group) of every recording the arguments name; group: the folder named, else the file's folder."""
    out: list[tuple[str, str]] = []
    for a in args:
        p = Path(a)
        if not p.exists() and any(c in a for c in _GLOB_CHARS):
            matches = sorted(glob.glob(a, recursive=True))
            if not matches:
                raise ConfigError(f"{a}: expected recordings matching this pattern, found none")
            for m in matches:
                out += _one(m)
            continue
        out += _one(a)
    return out


def expand_recording_paths(args: list[str]) -> list[str]:
    """The paths of :func:`expand_recordings`, each once, in the order named."""
    seen: set[str] = set()
    paths = []
    for path, _ in expand_recordings(args):
        if path not in seen:
            seen.add(path)
            paths.append(path)
    return paths


def _one(a: str) -> list[tuple[str, str]]:
    from pdr.io import detect_format

    p = Path(a)
    if not p.is_dir():
        return [(a, p.resolve().parent.name or "traces")]
    try:
        detect_format(p)  # a Sensor Logger export is a folder that is one recording
        return [(a, p.resolve().parent.name or "traces")]
    except Exception:  # noqa: BLE001 - a folder of recordings, searched below
        pass
    found = []
    for q in sorted(p.rglob("*")):
        if any(part.startswith(".") for part in q.relative_to(p).parts):
            continue
        try:
            if q.is_file() or q.is_dir():
                detect_format(q)
                found.append(str(q))
        except Exception:  # noqa: BLE001 - not a recording (a plan, a README): skipped
            continue
    # a Sensor Logger folder's own CSV files are not recordings of their own
    dirs = [f for f in found if Path(f).is_dir()]
    found = [f for f in found if not any(Path(f).is_relative_to(d) and f != d for d in dirs)]
    if not found:
        raise ConfigError(f"{a}: expected a folder holding recordings, found none")
    return [(f, p.resolve().name) for f in found]


#: what a recording's file name ends with, dropped from the name of its output
_RECORDING_SUFFIXES = (".pdr.zip", ".zip", ".txt", ".csv", ".json")


def _stem(part: str) -> str:
    for suf in _RECORDING_SUFFIXES:
        if part.lower().endswith(suf) and len(part) > len(suf):
            return part[: -len(suf)]
    return part


def output_names(paths: list[str]) -> list[str]:
    """A distinct file-name stem for each recording: its name less its suffix, with parent folders when names repeat.

    >>> output_names(["a/walk.txt", "b/walk.txt", "c/run.pdr.zip"])
    ['a__walk', 'b__walk', 'run']
    """
    parts = [Path(p).resolve().parts for p in paths]
    depth = [1] * len(paths)
    while True:
        names = ["__".join((*pp[len(pp) - d:-1], _stem(pp[-1]))) for pp, d in zip(parts, depth, strict=True)]
        clash = {n for n in names if names.count(n) > 1}
        grow = [i for i, n in enumerate(names) if n in clash and depth[i] < len(parts[i])]
        if not grow:
            return names
        for i in grow:
            depth[i] += 1


def outputs_for(paths: list[str], out: str | None, suffix: str, option: str) -> list[str | None]:
    """Where each recording's output goes: ``out`` itself for one recording; ``out/NAME{suffix}`` for several.

    For several recordings ``out`` names a folder (made when missing); None stays None (no such output).

    Raises
    ------
    ConfigError
        Several recordings and ``out`` is an existing file.
    """
    if out is None or len(paths) == 1:
        return [out] * len(paths)
    d = Path(out)
    if d.exists() and not d.is_dir():
        raise ConfigError(f"{option} {out}: expected a folder (one file per recording) for {len(paths)} "
                          "recordings, found a file")
    return [str(d / (n + suffix)) for n in output_names(paths)]


def make_parent(path: str | None) -> None:
    """Make the folder ``path`` is written into (the ``outputs_for`` folder of several recordings)."""
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)


def each_recording(paths: list[str], work, what: str) -> int:  # noqa: ANN001
    """Run ``work(i, path)`` for each recording; one recording's error ends the command as usual.

    With several, a recording that fails is listed at the end (``error: FILE: reason``) and the
    others go on; the exit code is then 2 (1 when a failure was an internal error).
    """
    if len(paths) == 1:
        work(0, paths[0])
        return 0
    from pdr.commands._common import batch_exit_code, failure_of, report_failures

    failures = []
    for i, path in enumerate(paths):
        try:
            work(i, path)
        except (KeyboardInterrupt, BrokenPipeError):
            raise
        except Exception as e:  # noqa: BLE001 - a recording's failure is listed, the others go on
            failures.append(failure_of(path, e))
    report_failures(failures, f"{len(failures)} of {len(paths)} recordings not {what}", total=len(paths))
    return batch_exit_code(failures)

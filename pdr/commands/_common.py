"""Helpers the subcommands share: output on the terminal (the library never prints).

- :func:`say`: one message line on stderr, its control characters (ESC, CR, newlines, the
  bidirectional controls) shown escaped (:func:`pdr.safe_text.printable`): a file, level or trace
  name cannot move the cursor, clear the screen or forge a second line. Every ``warning:`` and
  ``error:`` line of the helpers below goes through it.
- :func:`check_outputs`: no command writes over one of its own inputs (DESIGN.md).
- :func:`run_warnings` / :func:`report_run`: every fallback is a ``warning: FILE: ...`` line on
  stderr: the reader's repairs (``Trace.warnings``), the pipeline's warnings
  (``TrackResult.info["warnings"]``) and a refused online calibration (``info["calibration"]``).
- :func:`read_batch`, :class:`Failure`, :func:`report_failures`: a command over many recordings
  does every one it can and lists the others with their reasons at the end.
- :func:`dumps_json` / :func:`strict_json`: every command's JSON output is strict JSON, a
  non-finite number (NaN, ±inf) written as ``null`` (Python's ``NaN`` is not JSON).
"""

from __future__ import annotations

import os
import sys
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from pdr.errors import PdrInputError
from pdr.safe_files import OutputRefused, check_output
from pdr.safe_text import printable
from pdr.strict_json import dumps_json, strict_json

__all__ = [
    "say",
    "printable",
    "strict_json",
    "dumps_json",
    "report_warnings",
    "check_outputs",
    "OutputRefused",
    "run_warnings",
    "report_run",
    "report_trace",
    "Failure",
    "failure_of",
    "read_batch",
    "report_failures",
    "batch_exit_code",
]

PathLike = str | os.PathLike


# --------------------------------------------------------------------------- terminal lines


def say(line: str, stream: TextIO | None = None) -> None:
    r"""Print one message line (stderr by default) with its control characters shown escaped.

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> say("warning: level \x1b[31mred\r: skipped", buf)
    >>> buf.getvalue()
    'warning: level \\x1b[31mred\\r: skipped\n'
    """
    print(printable(line), file=sys.stderr if stream is None else stream)


# --------------------------------------------------------------------------- JSON output
# (written once in pdr.strict_json, a bottom module the library uses too)


def report_warnings(result: Any, where: str = "", stream: TextIO | None = None) -> None:
    """Print a track's warnings, one ``warning:`` line each, on stderr.

    Parameters
    ----------
    result : TrackResult
        A result of :func:`pdr.pipeline.run.run_pipeline`; its warnings are
        ``result.info["warnings"]``.
    where : str
        Prefix naming the input (e.g. the trace's path); empty for none.
    stream : file-like, optional
        Where to write; ``sys.stderr`` when not given.
    """
    for w in result.info.get("warnings", ()):
        say(f"warning: {where + ': ' if where else ''}{w}", stream)


# --------------------------------------------------------------------------- outputs vs inputs


def _relation(out: Path, inp: Path) -> str | None:
    """``"over"`` when ``out`` is the file (or folder) ``inp``, ``"into"`` when it lies inside the folder ``inp``."""
    try:
        if out.exists() and inp.exists() and os.path.samefile(out, inp):
            return "over"
    except OSError:
        pass
    ro = os.path.normcase(os.path.realpath(out))
    ri = os.path.normcase(os.path.realpath(inp))
    if ro == ri:
        return "over"
    if os.path.isdir(ri) and ro.startswith(ri.rstrip(os.sep) + os.sep):
        return "into"
    return None


def check_outputs(
    outputs: Iterable[tuple[str, PathLike | None]],
    inputs: Iterable[PathLike | None],
    folders: Iterable[str] = (),
) -> None:
    """Refuse an output path that is one of the command's inputs (or another output), or a link.

    A file output is first checked by :func:`pdr.safe_files.check_output` (an existing symbolic
    link, a folder or FIFO, the same device and inode as an input). An output is refused when it resolves to an input (``os.path.samefile`` when
    both exist, else ``os.path.realpath``; so symbolic and hard links count), when
    it lies inside an input that is a folder (a Sensor Logger export, an IMDF
    venue), or when two outputs are the same file. ``None`` entries are skipped.

    Parameters
    ----------
    outputs : (option, path) pairs
        E.g. ``[("--out", args.out), ("--plot", args.plot)]``.
    inputs : paths
        The recordings, map, calibration, profile... the command reads.
    folders : options
        Outputs that are folders written into (``evaluate --plot DIR``): one that is
        an input folder is refused as writing into it.

    Raises
    ------
    OutputRefused
        A :class:`~pdr.errors.ConfigError`: ``"--out X: refusing to write over the input X"`` (or ``into the input folder``,
        or ``over --out Y, the same file``).
    """
    outs = [(opt, Path(p)) for opt, p in outputs if p is not None and str(p) != ""]
    ins = [Path(p) for p in inputs if p is not None and str(p) != ""]
    as_folder = set(folders)
    for opt, out in outs:
        if opt not in as_folder or not out.is_dir():  # a file, or a file inside a folder option
            check_output(out, ins, opt)
        for inp in ins:
            rel = _relation(out, inp)
            if rel == "over" and opt in as_folder and inp.is_dir():
                rel = "into"
            if rel == "over":
                raise OutputRefused(f"{opt} {out}: refusing to write over the input {inp}")
            if rel == "into":
                raise OutputRefused(f"{opt} {out}: refusing to write into the input folder {inp}")
    for i, (opt_a, a) in enumerate(outs):
        for opt_b, b in outs[i + 1:]:
            if _relation(b, a) == "over":
                raise OutputRefused(f"{opt_b} {b}: refusing to write over {opt_a} {a}, the same file")


# --------------------------------------------------------------------------- warnings


def _strip_where(msg: str, names: Sequence[str]) -> str:
    """``msg`` without a leading ``"<name>: "`` (the caller prefixes the file itself)."""
    for n in names:
        if n and msg.startswith(n + ": "):
            return msg[len(n) + 2:]
    return msg


def _names(where: str, trace: Any) -> list[str]:
    md = getattr(trace, "metadata", None)
    return [where, str(getattr(md, "path", "") or "")]


_STREAMS = {
    "os": "the OS-calibrated stream is used",
    "raw-minus-os-bias": "the raw stream minus the OS's bias estimate is used",
    "raw": "the raw magnetometer is used without a calibration",
}


def _calibration_warning(result: Any, option: str | None, names: Sequence[str] = ()) -> str | None:
    """The line for a refused online calibration, or None when none was refused."""
    cal = result.info.get("calibration")
    if not isinstance(cal, dict) or cal.get("used", True):
        return None
    method = str(cal.get("method") or "?")
    reason = _strip_where(str(cal.get("reason") or "refused by its quality checks"), names)
    mag = str(result.info.get("magnetometer") or "")
    fallback = _STREAMS.get(mag, f"the {mag} magnetometer is used" if mag else "the heading has no calibration")
    if mag == "raw" and getattr(result, "refiner", None) is not None:
        fallback += " (its hard iron refined while walking)"
    if option:
        what = f"--online-calibration {option}" + (f" ({method})" if method != option else "")
    else:  # the pipeline's own choice: a raw magnetometer and no calibration given
        what = f"the online calibration of the raw magnetometer ({method}, chosen as no --calibration was given)"
    win = cal.get("window")
    if isinstance(win, dict) and win.get("label"):
        what += f" ({win['label']})"
    verdict = {"not-applicable": "not applicable", "failed": "could not be fitted"}.get(str(cal.get("status")), "refused")
    return f"{what} {verdict}: {reason}; {fallback}"


def run_warnings(
    trace: Any = None, result: Any = None, where: str = "", online_calibration: str | None = None
) -> list[str]:
    """The warning lines of one trace and its track, in order, each once, without the ``warning:`` prefix.

    Parameters
    ----------
    trace : Trace, optional
        Its reader's repairs (``trace.warnings``: rows dropped, a glitch masked...).
    result : TrackResult, optional
        Its pipeline's warnings (``info["warnings"]``: a compass ignored...) and a refused
        online calibration (``info["calibration"]["used"] is False``).
    where : str
        The file named at the start of each line (a message that already starts with it
        is not named twice).
    online_calibration : str, optional
        The ``--online-calibration`` the user gave (named in the message).

    Returns
    -------
    list of str
        ``"FILE: message"`` lines.
    """
    names = _names(where, trace if trace is not None else None)
    msgs: list[str] = []
    if trace is not None:
        msgs += [str(w) for w in getattr(trace, "warnings", ()) or ()]
    if result is not None:
        msgs += [str(w) for w in result.info.get("warnings", ()) or ()]
        c = _calibration_warning(result, online_calibration, names)
        if c is not None:
            msgs.append(c)
    out: list[str] = []
    for m in msgs:
        line = f"{where}: {_strip_where(m, names)}" if where else m
        if line not in out:
            out.append(line)
    return out


def _emit(lines: Iterable[str], stream: TextIO | None, seen: set[str] | None) -> None:
    for line in lines:
        if seen is not None:
            if line in seen:
                continue
            seen.add(line)
        say(f"warning: {line}", stream)


def report_trace(trace: Any, where: str, stream: TextIO | None = None, seen: set[str] | None = None) -> None:
    """Print a trace's reader warnings (``warning: FILE: ...``) on stderr; ``seen`` prints each once."""
    _emit(run_warnings(trace, None, where), stream, seen)


def report_run(
    trace: Any,
    result: Any,
    where: str,
    online_calibration: str | None = None,
    stream: TextIO | None = None,
    seen: set[str] | None = None,
) -> None:
    """Print every warning of one trace and its track (see :func:`run_warnings`) on stderr.

    ``seen`` (a set shared between calls) prints a line already printed no more: a trace
    run twice (``pdr demo``) or its reader warnings already shown.
    """
    _emit(run_warnings(trace, result, where, online_calibration), stream, seen)


# --------------------------------------------------------------------------- batches


@dataclass(frozen=True)
class Failure:
    """A recording a batch command could not use: its file and the one-line reason."""

    file: str
    error: str
    internal: bool = False

    def to_dict(self) -> dict[str, str]:
        """``{"file", "error"}`` (the JSON ``failures`` entries)."""
        return {"file": self.file, "error": self.error}


def failure_of(file: PathLike, exc: BaseException, trace: Any = None) -> Failure:
    """The :class:`Failure` of ``file`` for an exception: bad input, or an internal error (exit 1).

    The message loses a leading ``"FILE: "`` (the file is its own field); an internal error
    is ``"internal error: Type: message"`` (``PDR_DEBUG=1`` prints its traceback).
    """
    f = str(file)
    names = _names(f, trace)
    if isinstance(exc, PdrInputError):
        msg = str(exc)
        internal = False
    elif isinstance(exc, OSError):
        msg = f"{exc.filename}: {exc.strerror or exc}" if exc.filename else str(exc.strerror or exc)
        internal = False
    else:
        if os.environ.get("PDR_DEBUG"):
            traceback.print_exception(exc)
        msg = f"internal error: {type(exc).__name__}: {exc}"
        internal = True
    msg = " ".join(_strip_where(msg, names).split())  # one line
    return Failure(f, msg, internal)


def read_batch(paths: Sequence[PathLike], format: str | None = None) -> list[tuple[str, Any]]:  # noqa: A002
    """Read every recording that can be read; a :class:`Failure` in place of each other.

    ``format``: the recordings' format (``--format``), None to detect each.

    All of them are read by :func:`pdr.io.read_traces` (in parallel); when one
    fails there, each is read again on its own so that the others are kept.

    Returns
    -------
    list of (path, Trace or Failure)
        In the order of ``paths``.
    """
    from pdr.io import read_trace, read_traces

    names = [str(p) for p in paths]
    try:
        return list(zip(names, read_traces(names, format=format), strict=True))
    except Exception:  # noqa: BLE001 - which file failed, and why, is found below
        pass
    out: list[tuple[str, Any]] = []
    for p in names:
        try:
            out.append((p, read_trace(p, format=format)))
        except Exception as e:  # noqa: BLE001 - a file's failure is listed, the batch goes on
            out.append((p, failure_of(p, e)))
    return out


def report_failures(
    failures: Sequence[Failure], summary: str, total: int = 2, stream: TextIO | None = None
) -> None:
    """Print the failures at the end of a batch: one ``error: FILE: reason`` line each, then ``error: summary``.

    A batch of one (``total`` 1) prints its one error line alone, as a single-file command does.
    """
    if not failures:
        return
    for f in failures:
        say(f"error: {f.file}: {f.error}", stream)
    if total > 1:
        say(f"error: {summary}", stream)


def batch_exit_code(failures: Sequence[Failure]) -> int:
    """0 when nothing failed, 1 when a failure was an internal error, else 2."""
    if not failures:
        return 0
    return 1 if any(f.internal for f in failures) else 2

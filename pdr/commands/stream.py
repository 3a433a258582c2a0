"""``pdr stream``: the heading provider on a pipe: JSON lines in (samples), JSON lines out (headings).

Input (stdin), one sample a line, in the Android device frame (x right of the screen, y to its
top, z out of it)::

    {"t_s": 12.34, "type": "acc", "x": 0.1, "y": 4.9, "z": 8.5}

``type`` is ``acc`` (specific force with gravity, m/s²), ``gyro`` (rad/s), ``mag`` (µT,
OS-calibrated) or ``mag_uncal`` (µT, raw); ``t_s`` is seconds on any clock shared by the sensors.
Samples may come up to ``--reorder-window-s`` out of time order. Other keys are ignored.

Output (stdout), one :meth:`pdr.heading.provider.HeadingEstimate.to_dict` a line, each written and
flushed as soon as the input line that releases it has been read::

    {"t_s": 12.33, "heading_deg": 87.2, "device_heading_deg": 86.9, "accuracy_deg": 2.1,
     "heading_reference": "true", "disturbed": false}

The north: ``magnetic`` without a place, ``true`` with ``--lat/--lon`` (or a georeferenced
``--map``), ``grid`` with ``--map`` (the plan's north angle).

One magnetometer stream is used (as ``pdr track`` chooses): with ``--calibration``, ``mag_uncal``
(the calibration applied) and ``mag`` is ignored; without, ``mag``, and ``mag_uncal`` (with no
calibration but the hard iron the provider refines online) only until the first ``mag`` sample.
Each rule says so once on stderr when it applies.

Refuse or degrade (DESIGN.md): a malformed line (not JSON, a missing or mistyped key, an unknown
type, a non-finite number, a value outside the physical ranges of :data:`LIMITS`, longer than
:data:`MAX_LINE_CHARS`, or a time more than the reorder window behind the newest sample, which
the provider drops as late) is named on stderr with its line number and skipped; the first
:data:`MAX_WARNINGS` are printed, the rest counted and reported at the end. Blank lines are
ignored. End of input: the reorder buffer is flushed, exit 0. A closed stdout (``| head``) ends
quietly with exit 0; Ctrl-C with 130.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import sys
from dataclasses import dataclass
from typing import Any, TextIO

from pdr.commands._common import dumps_json, say
from pdr.commands._provider import ProviderRecipe, provider_recipe

__all__ = ["HELP", "add_arguments", "run", "stream", "StreamStats", "ProviderRecipe", "provider_recipe", "LIMITS", "MAX_LINE_CHARS", "MAX_WARNINGS"]

HELP = "heading from sensor samples: JSON lines in on stdin, one heading estimate a line out on stdout"

#: Longest input line read, characters (without its newline); a longer one is skipped unread.
MAX_LINE_CHARS = 4096
#: Malformed-line warnings printed before the rest are only counted.
MAX_WARNINGS = 20
#: Largest magnitude |(x, y, z)| accepted per sample type, in its unit (a phone's sensors saturate
#: well below: accelerometers ~160 m/s², gyroscopes ~35 rad/s, magnetometers ~5000 µT).
LIMITS = {"acc": 200.0, "gyro": 50.0, "mag": 5000.0, "mag_uncal": 5000.0}
_UNITS = {"acc": "m/s²", "gyro": "rad/s", "mag": "µT", "mag_uncal": "µT"}
_LIM2 = {k: v * v for k, v in LIMITS.items()}
#: |t_s| bound, s: beyond it a double's spacing exceeds 15 µs (and a unix time in ns was sent as s).
_T_MAX_S = 1e11
_KEYS = ("t_s", "type", "x", "y", "z")
_NUM = (float, int)  # exact types: bool (an int subclass) is refused


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr stream``."""
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = (
        "input: one sample a line on stdin, Android device frame, e.g.\n"
        '  {"t_s": 12.34, "type": "acc", "x": 0.1, "y": 4.9, "z": 8.5}\n'
        "  type: acc (m/s², with gravity), gyro (rad/s), mag (µT, OS-calibrated), mag_uncal (µT, raw);\n"
        "  t_s: seconds on any clock the sensors share; up to --reorder-window-s out of order.\n"
        "output: one heading a line on stdout, e.g.\n"
        '  {"t_s": 12.33, "heading_deg": 87.2, "device_heading_deg": 86.9, "accuracy_deg": 2.1,\n'
        '   "heading_reference": "true", "disturbed": false}\n'
        "a malformed line is named on stderr and skipped; each heading is written once the input is\n"
        "--reorder-window-s past it: it lags the newest sample by that window (50 ms by default; up\n"
        "to one sample period more)."
    )
    p.add_argument("--lat", type=float, metavar="DEG", help="latitude of the place (with --lon): headings 'true'")
    p.add_argument("--lon", type=float, metavar="DEG", help="longitude of the place, east positive")
    p.add_argument("--date", metavar="YYYY-MM-DD", help="date of the magnetic model (default: today, UTC)")
    p.add_argument("--calibration", metavar="CAL.json", help="magnetometer calibration (pdr calibrate), "
                   "applied to 'mag_uncal' samples")
    p.add_argument("--map", metavar="MAP", help="floor plan: headings 'grid' (its north angle); a georeferenced "
                   "plan also gives the place")
    p.add_argument("--level", metavar="L", help="level of a multi-level plan (id, name or ordinal)")
    p.add_argument("--device-profile", metavar="FILE",
                   help="the phone's magnetometer profile: its hard iron starts the online refinement of "
                   "'mag_uncal', and the refined one is written back at the end of input (created when missing)")
    p.add_argument("--profile", metavar="P.json",
                   help="the walker's stride profile (pdr profile): its holding offset is added to every heading "
                   "and its phone's gyro yaw bias starts the filter's (its scale multiplies the turn), as pdr track --causal-heading --profile")
    p.add_argument("--reorder-window-s", type=float, default=0.05, metavar="S",
                   help="samples may arrive this late, s (0..5; default 0.05); later ones are skipped")


@dataclass
class StreamStats:
    """What one run of :func:`stream` saw.

    Attributes
    ----------
    lines : int
        Input lines read (blank ones included).
    samples : int
        Samples given to the provider.
    estimates : int
        Estimates written.
    skipped : int
        Malformed lines skipped (late samples included).
    late : int
        Of those, samples the provider dropped as later than the reorder window.
    ignored : int
        Well-formed samples of a magnetometer stream not used (module docstring).
    """

    lines: int = 0
    samples: int = 0
    estimates: int = 0
    skipped: int = 0
    late: int = 0
    ignored: int = 0


# --- options ------------------------------------------------------------------------------------


def _provider(args: argparse.Namespace, err: TextIO) -> Any:
    """The :class:`~pdr.heading.provider.HeadingProvider` the options ask for (ConfigError, OSError: exit 2)."""
    from pdr.commands._batch import load_profile

    return provider_recipe(args, err).with_profile(load_profile(getattr(args, "profile", None)), holding_offset=True).make()


def _save_profile(args: argparse.Namespace, prov: Any, err: TextIO) -> None:
    """End of input: write the refined hard iron back to ``--device-profile``."""
    if not getattr(args, "device_profile", None):
        return
    from pdr.calibration.online import DeviceProfile

    dev = DeviceProfile.load(args.device_profile)
    ref = prov.refiner
    if ref is None or ref.n_rows == 0:
        say(f"warning: pdr stream: --device-profile: no raw magnetometer ('mag_uncal') refined; "
              f"{args.device_profile} left as it was", err)
        return
    new = dev.updated(ref)
    new.save(args.device_profile)
    h = ", ".join(f"{v:.1f}" for v in new.hard_iron_ut) if new.hard_iron_ut else "none yet"
    say(f"pdr stream: {args.device_profile}: hard iron ({h}) µT after {new.recordings} recording(s)", err)


# --- malformed lines ----------------------------------------------------------------------------


def _json_type(v: object) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return f"the number {v!r}"
    if isinstance(v, str):
        return f"the string {v[:40]!r}" if len(v) <= 40 else f"a string of {len(v)} characters"
    return {dict: "an object", list: "an array"}.get(type(v), type(v).__name__)


def _parse(raw: str) -> tuple[Any, str, Any, Any, Any] | str | None:
    """A line as ``(t_s, type, x, y, z)``, or why it is not one, or None for a blank line.

    The reason reads ``"expected ..., found ..."``. The loop's fast path takes the well-formed
    lines without calling this; it gives the same answer for them.
    """
    text = raw.strip()
    if not text:
        return None
    try:
        d = json.loads(text)
    except RecursionError:
        return "expected a JSON object, found JSON nested too deep"
    except ValueError as e:
        shown = text if len(text) <= 40 else text[:37] + "..."
        col = getattr(e, "colno", None)
        return f"expected a JSON object, found {shown!r} ({getattr(e, 'msg', e)}{f' at column {col}' if col else ''})"
    if not isinstance(d, dict):
        return f"expected a JSON object {{\"t_s\", \"type\", \"x\", \"y\", \"z\"}}, found {_json_type(d)}"
    missing = [k for k in _KEYS if k not in d]
    if missing:
        have = ", ".join(repr(k) for k in list(d)[:8]) + (", ..." if len(d) > 8 else "")
        return f"expected the key{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}, " \
               f"found {'keys ' + have if d else 'an empty object'}"
    kind = d["type"]
    if not (isinstance(kind, str) and kind in LIMITS):
        return f"'type': expected one of {', '.join(map(repr, LIMITS))}, found {_json_type(kind)}"
    for k in ("t_s", "x", "y", "z"):
        v = d[k]
        if type(v) not in _NUM:
            return f"{k!r}: expected a number, found {_json_type(v)}"
        try:
            fv = float(v)
        except OverflowError:
            fv = math.inf
        if not math.isfinite(fv):
            return f"{k!r}: expected a finite number, found {v!r}"
    t = float(d["t_s"])
    if not abs(t) < _T_MAX_S:
        return f"'t_s': expected seconds with |t_s| < {_T_MAX_S:g}, found {t!r}"
    x, y, z = (float(d[k]) for k in "xyz")
    n = math.sqrt(x * x + y * y + z * z)
    if not n <= LIMITS[kind]:
        return f"{kind!r}: expected |(x, y, z)| <= {LIMITS[kind]:g} {_UNITS[kind]}, found {n:.6g} {_UNITS[kind]}"
    return d["t_s"], kind, d["x"], d["y"], d["z"]


class _Warner:
    """Line warnings on stderr, the first ``cap`` printed, the rest counted."""

    def __init__(self, err: TextIO, cap: int) -> None:
        self.err, self.cap, self.n = err, cap, 0

    def line(self, n: int, msg: str) -> None:
        self.n += 1
        if self.n <= self.cap:
            say(f"pdr stream: line {n}: {msg}", self.err)
        elif self.n == self.cap + 1:
            say(f"pdr stream: line {n}: more than {self.cap} lines skipped; the rest are counted, "
                  "and reported at the end", self.err)

    def note(self, msg: str) -> None:
        say(f"warning: pdr stream: {msg}", self.err)


class _MagPolicy:
    """Which magnetometer samples reach the provider (module docstring): one stream, said once.

    ``special`` holds the types :meth:`use` must see; it empties (or stops matching) once the
    choice is settled, so that the common case costs one set lookup a line.
    """

    def __init__(self, calibrated: bool, warn: _Warner) -> None:
        self.calibrated, self.warn = calibrated, warn
        self.special = {"mag"} if calibrated else {"mag", "mag_uncal"}
        self.ignored = 0
        self.noted: set[str] = set()

    def use(self, kind: str, n: int) -> bool:
        if self.calibrated:  # kind == "mag"
            self._once(f"line {n}: 'mag' samples (OS-calibrated) are ignored: --calibration applies to "
                       "'mag_uncal' (raw) samples")
            self.ignored += 1
            return False
        if kind == "mag":  # the first one: from now on mag_uncal is ignored
            self.special.discard("mag")
            return True
        if "mag" not in self.special:
            self._once(f"line {n}: 'mag_uncal' samples are ignored: the 'mag' (OS-calibrated) stream is used "
                       "(give --calibration to use the raw one)")
            self.ignored += 1
            return False
        self._once(f"line {n}: 'mag_uncal' samples without --calibration: used with no calibration but the "
                   "hard iron the provider learns while walking, until a 'mag' sample comes")
        return True

    def _once(self, msg: str) -> None:
        key = msg.split(": ", 1)[1]
        if key not in self.noted:
            self.noted.add(key)
            self.warn.note(msg)


# --- the loop -----------------------------------------------------------------------------------


_OUT_KEYS = ("t_s", "heading_deg", "device_heading_deg", "accuracy_deg", "heading_reference", "disturbed")
_JSON_BOOL = {True: "true", False: "false"}
_REFERENCES = frozenset(("magnetic", "true", "grid"))


def _line(est: Any) -> str:
    """``json.dumps(est.to_dict())`` and a newline, the same text, in half the time (tests/test_stream.py).

    json.dumps spends most of its ~4 µs setting up its encoder; the fast path formats the known
    keys itself (a float's JSON is its repr). Anything else (a new key, a non-finite number, which
    becomes null, not JSON's invalid NaN) takes json.dumps.
    """
    d = est.to_dict()
    if tuple(d) == _OUT_KEYS:
        t, h, dh, a = d["t_s"], d["heading_deg"], d["device_heading_deg"], d["accuracy_deg"]
        ref, dist = d["heading_reference"], d["disturbed"]
        if (type(t) is float and type(h) is float and type(dh) is float and type(a) is float
                and t - t + h - h + dh - dh + a - a == 0.0 and ref in _REFERENCES and type(dist) is bool):
            return (f'{{"t_s": {t!r}, "heading_deg": {h!r}, "device_heading_deg": {dh!r}, "accuracy_deg": {a!r}, '
                    f'"heading_reference": "{ref}", "disturbed": {_JSON_BOOL[dist]}}}\n')
    return dumps_json(d) + "\n"  # a non-finite number is not JSON: null


def stream(provider: Any, inp: TextIO, out: TextIO, err: TextIO, *, calibrated: bool = False,
           max_line_chars: int = MAX_LINE_CHARS, max_warnings: int = MAX_WARNINGS) -> StreamStats:
    """Feed JSON-line samples from ``inp`` to ``provider``; write every estimate to ``out``.

    Parameters
    ----------
    provider : HeadingProvider
    inp : text file
        Read line by line, at most ``max_line_chars`` + 1 characters at a time: a longer line
        is skipped without being held whole. (``run`` reads stdin as UTF-8, an invalid byte
        as U+FFFD, so a line of binary garbage is one malformed line, not the end.)
    out, err : text files
        Estimates, one JSON object a line, flushed after each input line that releases any;
        warnings.
    calibrated : bool
        A calibration was given: ``mag_uncal`` is the magnetometer stream (module docstring).
    max_line_chars, max_warnings : int
        :data:`MAX_LINE_CHARS`, :data:`MAX_WARNINGS`.

    Returns
    -------
    StreamStats
        After the end of input and the provider's flush.
    """
    if not isinstance(inp.read(0), str):
        raise TypeError("pdr stream: expected a text file to read the samples from, found a binary one")
    warn = _Warner(err, max_warnings)
    mags = _MagPolicy(calibrated, warn)
    special = mags.special
    readline, limit = inp.readline, max_line_chars + 1
    # the fast path: raw_decode is json.loads less its checks of the ends, done here for a sample line
    decode, push, write, flush, line = json.JSONDecoder().raw_decode, provider.push, out.write, out.flush, _line
    lim2, num, t_max = _LIM2, _NUM, _T_MAX_S
    n = late = samples = n_est = 0
    newest = -math.inf
    while True:
        raw = readline(limit)
        if not raw:
            break
        n += 1
        if len(raw) == limit and raw[-1] != "\n":
            while raw and raw[-1] != "\n":  # the rest of the line, a bounded piece at a time
                raw = readline(65536)
            warn.line(n, f"expected a line of at most {max_line_chars} characters, found a longer one")
            continue
        try:
            d, end = decode(raw)
            t, kind, x, y, z = d["t_s"], d["type"], d["x"], d["y"], d["z"]
            ok = ((end >= len(raw) - 1 or not raw[end:].strip())
                  and type(t) in num and type(x) in num and type(y) in num and type(z) in num
                  and -t_max < t < t_max and x * x + y * y + z * z <= lim2[kind])
        except (ValueError, KeyError, TypeError, IndexError, RecursionError):
            ok = False
        if not ok:  # a blank line, leading blanks, or a bad line: the slow path says which
            r = _parse(raw)
            if r is None:
                continue
            if type(r) is str:
                warn.line(n, r)
                continue
            t, kind, x, y, z = r
        if kind in special and not mags.use(kind, n):
            continue
        ests = push(t, kind, (x, y, z))
        if provider.late_samples != late:
            late = provider.late_samples
            window = provider.config.reorder_window_s
            warn.line(n, f"expected t_s >= {newest - window:.6f} (at most the reorder window {window:g} s "
                         f"behind the newest sample, t_s {newest:.6f}), found {t:.6f}; a late sample is dropped")
            continue
        if t > newest:
            newest = t
        samples += 1
        if ests:
            for e in ests:
                write(line(e))
            flush()
            n_est += len(ests)
    ests = provider.flush()
    for e in ests:
        write(line(e))
    flush()
    st = StreamStats(lines=n, samples=samples, estimates=n_est + len(ests), skipped=warn.n, late=late,
                     ignored=mags.ignored)
    if warn.n > max_warnings:
        say(f"pdr stream: {warn.n - max_warnings} more malformed lines not shown ({warn.n} of {n} lines "
              "skipped in all)", err)
    if provider.dropped_samples:
        warn.note(f"{provider.dropped_samples} samples dropped: the reorder buffer held its "
                  f"{provider.MAX_PENDING} samples (a clock that did not advance, or a flood within one "
                  "reorder window)")
    if st.samples and not st.estimates:
        warn.note(f"no heading estimate from {st.samples} samples: expected 'acc', 'gyro' and a magnetometer "
                  "('mag', or 'mag_uncal'), the gyroscope after the others have begun")
    return st


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so Python's exit flush does not complain."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError, AttributeError):  # no real file behind sys.stdout (a test's capture)
        pass


def run(args: argparse.Namespace) -> int:
    """Read samples on stdin until its end; write estimates on stdout."""
    if getattr(args, "device_profile", None):  # refused before the stream, not at its end
        from pdr.commands._common import check_outputs

        check_outputs([("--device-profile", args.device_profile)],
                      [getattr(args, "calibration", None), getattr(args, "map", None)])
    prov = _provider(args, sys.stderr)
    buf = getattr(sys.stdin, "buffer", None)
    # stdin as UTF-8 whatever the locale, a bad byte as U+FFFD (one malformed line, not a crash)
    inp = sys.stdin if buf is None else io.TextIOWrapper(buf, encoding="utf-8", errors="replace")
    try:
        stream(prov, inp, sys.stdout, sys.stderr,
               calibrated=args.calibration is not None or prov.calibration is not None)
    except BrokenPipeError:
        _quiet_stdout()
    finally:
        if buf is not None:
            inp.detach()  # leave sys.stdin's buffer open
    _save_profile(args, prov, sys.stderr)
    return 0

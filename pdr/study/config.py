"""The study's grid: :class:`StudyConfig` and its TOML file (:func:`load_study_config`).

The grid is calibrations x heading sources x declination x positioner, with the sensitivity runs
(:class:`SensitivityConfig`); :mod:`pdr.study.run` re-exports these names.
"""

from __future__ import annotations

import dataclasses
import math
import reprlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pdr.errors import ConfigError
from pdr.safe_text import printable

__all__ = [
    "CALIBRATIONS",
    "FALLBACKS",
    "PAPER_METHODS",
    "STUDY_PARTICLES",
    "SensitivityConfig",
    "StudyConfig",
    "cell_name",
    "load_study_config",
]


#: The calibration choices of the default grid (the paper's three, the better fits, the OS's own).
CALIBRATIONS = ("none", "paper-hard-iron", "paper-hv", "paper-sensor", "sphere", "ellipsoid", "gyro-hard-iron",
                "auto", "os")
#: The paper's methods, and the better fits, as the report ranks them.
PAPER_METHODS = ("paper-hard-iron", "paper-hv", "paper-sensor")
FALLBACKS = ("os", "skip")


#: Map matching's cloud in a study: 1,000 particles, not ``pdr track --match``'s 5,000
#: (:data:`pdr.position.match_config.DEFAULT_PARTICLES`). A study compares its choices walk by walk, each
#: matched with the same cloud; with 5,000 the default study of ``bench/bench_study.py`` (50 walks × 72
#: choices, ``--jobs 2``) takes 358 s against 179 s.
STUDY_PARTICLES = 1000


@dataclass(frozen=True)
class SensitivityConfig:
    """The pipeline the heading bias and noise are injected into, and their values.

    Attributes
    ----------
    calibration, heading : str
        Its calibration method and heading source.
    declination : bool
    map_matching : bool
    bias_deg : tuple of float
        Constant biases added to every step's heading, deg clockwise (0..10 by default).
    noise_deg : tuple of float
        1-σ of a white noise added to each step's heading, deg.
    noise_seeds : int
        Draws of the noise per σ (averaged).
    """

    calibration: str = "os"
    heading: str = "fusion"
    declination: bool = True
    map_matching: bool = False
    bias_deg: tuple[float, ...] = tuple(float(b) for b in range(11))
    noise_deg: tuple[float, ...] = (0.0, 5.0, 10.0, 15.0, 20.0)
    noise_seeds: int = 3


@dataclass(frozen=True)
class StudyConfig:
    """The study's grid and options (frozen).

    Attributes
    ----------
    calibrations : tuple of str
        Methods of :data:`pdr.calibration.METHODS` fitted to each walk.
    headings : tuple of str
        Heading sources (``compass``, ``fusion``, ...).
    declinations : tuple of bool
        Declination on (WMM) and / or off.
    map_matching : tuple of bool
        Dead reckoning (False) and / or map matching (True).
    fallback : {"os", "skip"}
        What a refused calibration does: the OS-calibrated stream, or the walk left out of that method.
    profile : str or None
        A stride profile JSON (``pdr profile``) used for every walk; None: the population default.
    particles, seed : int
        Map matching's particles (:data:`STUDY_PARTICLES`, not the matcher's own default) and seed.
    sensitivity : SensitivityConfig
    source : str
        Where the config came from (a TOML file, or ``defaults``).
    field_reference : {"self", "wmm"}
        ``self``: every fit judged by its own consistency (the World Magnetic Model warns);
        ``wmm``: the model's strength and dip gate the fits (``[options] field_reference``).
    """

    calibrations: tuple[str, ...] = CALIBRATIONS
    headings: tuple[str, ...] = ("compass", "fusion")
    declinations: tuple[bool, ...] = (True, False)
    map_matching: tuple[bool, ...] = (False, True)
    fallback: str = "os"
    profile: str | None = None
    particles: int = STUDY_PARTICLES
    seed: int = 0
    sensitivity: SensitivityConfig = field(default_factory=SensitivityConfig)
    source: str = "defaults"
    field_reference: str = "self"

    def cells(self) -> list[tuple[str, str, bool, bool]]:
        """Every (calibration, heading, declination, map matching) of the grid, in the report's order."""
        return [(c, h, d, m) for c in self.calibrations for h in self.headings for d in self.declinations
                for m in self.map_matching]

    def to_dict(self) -> dict:
        """JSON-ready."""
        return dataclasses.asdict(self)


def cell_name(cell: Sequence[Any]) -> str:
    """``"os / fusion / decl on / DR"``: a grid cell's name in the tables."""
    c, h, d, m = cell
    return f"{c} / {h} / decl {'on' if d else 'off'} / {'MM' if m else 'DR'}"


#: Largest study config file read, bytes.
MAX_CONFIG_BYTES = 100_000
#: Most values in one list of the config (a grid's choices, before duplicates are dropped).
MAX_CHOICES = 64
#: Most values in ``sensitivity.bias_deg`` and in ``sensitivity.noise_deg`` (each is a pipeline run per walk).
MAX_SENSITIVITY_VALUES = 41
#: Deepest nesting of tables and lists the config may hold (a table, a list of scalars in it).
MAX_DEPTH = 3

_SHOW = reprlib.Repr()
_SHOW.maxlevel, _SHOW.maxstring, _SHOW.maxother, _SHOW.maxlist = 2, 40, 40, 4


def _show(v: Any) -> str:
    """A value in a message: short, one line, its control characters escaped."""
    return printable(_SHOW.repr(v))


def _type_name(v: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
            dict: "a table"}.get(type(v), f"a {type(v).__name__}")


def _too_deep(v: Any, levels: int) -> bool:
    """True when ``v`` nests tables or lists more than ``levels`` deep (walked no deeper than that)."""
    if not isinstance(v, (dict, list)):
        return False
    if levels == 0:
        return True
    return any(_too_deep(x, levels - 1) for x in (v.values() if isinstance(v, dict) else v))


def _choices(where: str, key: str, v: Any, allowed: Sequence[Any] | None, kind: type) -> tuple:
    vals = v if isinstance(v, list) else [v]
    if not vals:
        raise ConfigError(f"{where}: {key}: expected at least one choice, found an empty list")
    if len(vals) > MAX_CHOICES:
        raise ConfigError(f"{where}: {key}: expected at most {MAX_CHOICES} choices, found {len(vals)}")
    for x in vals:
        if not isinstance(x, kind) or (kind is not bool and isinstance(x, bool)):
            raise ConfigError(f"{where}: {key}: expected {kind.__name__} values, found {_type_name(x)} {_show(x)}")
        if allowed is not None and x not in allowed:
            raise ConfigError(f"{where}: {key}: expected one of {', '.join(map(str, allowed))}, found {_show(x)}")
    return tuple(dict.fromkeys(vals))


def _one(where: str, key: str, v: Any, allowed: Sequence[Any] | None, kind: type) -> Any:
    """A key that holds one value (not a list): checked as :func:`_choices` checks each choice."""
    if isinstance(v, list):
        raise ConfigError(f"{where}: {key}: expected one {kind.__name__} value, found a list {_show(v)}")
    return _choices(where, key, v, allowed, kind)[0]


def _numbers(where: str, key: str, v: Any, lo: float, hi: float) -> tuple[float, ...]:
    vals = v if isinstance(v, list) else [v]
    if len(vals) > MAX_SENSITIVITY_VALUES:
        raise ConfigError(f"{where}: {key}: expected at most {MAX_SENSITIVITY_VALUES} numbers, found {len(vals)}")
    out = []
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and lo <= x <= hi):
            raise ConfigError(f"{where}: {key}: expected numbers in {lo:g}..{hi:g}, found {_type_name(x)} {_show(x)}")
        out.append(float(x))
    if not out:
        raise ConfigError(f"{where}: {key}: expected at least one number, found an empty list")
    return tuple(out)


def _whole(where: str, key: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"{where}: {key}: expected a whole number in {lo}..{hi}, found {_type_name(v)} {_show(v)}")
    return v


def _only(where: str, table: str, d: dict, keys: Sequence[str]) -> None:
    unknown = sorted(set(d) - set(keys))
    if unknown:
        shown = ", ".join(printable(k)[:40] for k in unknown[:5]) + (f" and {len(unknown) - 5} more" if len(unknown) > 5 else "")
        raise ConfigError(f"{where}: [{table}]: expected keys {', '.join(keys)}, found {shown}")


def _read_toml(path: str | Path, where: str) -> dict:
    """The TOML document of a small regular UTF-8 file."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    from pdr.strict_json import read_text_file

    text = read_text_file(path, where, MAX_CONFIG_BYTES, "TOML study config")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{where}: expected a TOML study config, found invalid TOML ({printable(e)})") from None
    except RecursionError:
        raise ConfigError(f"{where}: expected a TOML study config a few levels deep, found nesting too deep "
                          f"to parse") from None
    return doc


def load_study_config(path: str | Path | None = None) -> StudyConfig:
    """The study's config from a TOML file (None: :class:`StudyConfig` defaults, every choice).

    The file::

        [grid]
        calibration = ["os", "sphere", "paper-hv"]   # pdr.calibration.METHODS
        heading = ["compass", "fusion"]              # heading sources
        declination = [true, false]
        map_matching = [false, true]

        [options]
        fallback = "os"          # a refused calibration: "os" stream, or "skip" the walk
        field_reference = "self" # "wmm": the World Magnetic Model gates the fits (default: it warns)
        profile = "me.json"      # stride profile (relative to the TOML file); default: population
        particles = 1000
        seed = 0

        [sensitivity]
        calibration = "os"
        heading = "fusion"
        declination = true
        map_matching = false
        bias_deg = [0, 2, 4, 6, 8, 10]
        noise_deg = [0, 10, 20]
        noise_seeds = 3

    The file is read as the other inputs are: a regular file (no FIFO, no device) of at most
    :data:`MAX_CONFIG_BYTES`, UTF-8 with no NUL byte, nested at most :data:`MAX_DEPTH` levels; a
    list holds at most :data:`MAX_CHOICES` choices (``bias_deg`` and ``noise_deg`` at most
    :data:`MAX_SENSITIVITY_VALUES` numbers each); a key of one value (``fallback``,
    ``sensitivity.heading``...) refuses a list, a number key refuses a boolean.

    Raises
    ------
    ConfigError
        Not TOML, an unknown table, key or choice, a value of the wrong type, a list too long, a
        file too large, not a regular file or not UTF-8 (the message names the file and the key).
    """
    if path is None:
        return StudyConfig()
    from pdr.calibration import METHODS
    from pdr.heading.sources import HEADING_SOURCES

    where = printable(path)
    doc = _read_toml(path, where)
    _only(where, "top level", doc, ("grid", "options", "sensitivity"))
    for t in doc:
        if not isinstance(doc[t], dict):
            raise ConfigError(f"{where}: {t}: expected a table [{t}], found {_type_name(doc[t])}")
    if _too_deep(doc, MAX_DEPTH):
        raise ConfigError(f"{where}: expected tables of values and lists of values (at most {MAX_DEPTH} levels), "
                          f"found deeper nesting")
    kw: dict[str, Any] = {"source": where}
    g = doc.get("grid", {})
    _only(where, "grid", g, ("calibration", "heading", "declination", "map_matching"))
    heads = tuple(HEADING_SOURCES)
    if "calibration" in g:
        kw["calibrations"] = _choices(where, "grid.calibration", g["calibration"], METHODS, str)
    if "heading" in g:
        kw["headings"] = _choices(where, "grid.heading", g["heading"], heads, str)
    if "declination" in g:
        kw["declinations"] = _choices(where, "grid.declination", g["declination"], None, bool)
    if "map_matching" in g:
        kw["map_matching"] = _choices(where, "grid.map_matching", g["map_matching"], None, bool)
    o = doc.get("options", {})
    _only(where, "options", o, ("fallback", "profile", "particles", "seed", "field_reference"))
    if "fallback" in o:
        kw["fallback"] = _one(where, "options.fallback", o["fallback"], FALLBACKS, str)
    if "field_reference" in o:
        kw["field_reference"] = _one(where, "options.field_reference", o["field_reference"], ("self", "wmm"), str)
    if "profile" in o:
        if not isinstance(o["profile"], str) or not o["profile"] or len(o["profile"]) > 4096:
            raise ConfigError(f"{where}: options.profile: expected the path of a stride profile, found "
                              f"{_type_name(o['profile'])} {_show(o['profile'])}")
        p = Path(o["profile"])
        kw["profile"] = str(p if p.is_absolute() else Path(path).parent / p)
    for key, lo, hi in (("particles", 10, 100000), ("seed", 0, 2**31 - 1)):
        if key in o:
            kw[key] = _whole(where, f"options.{key}", o[key], lo, hi)
    s = doc.get("sensitivity", {})
    _only(where, "sensitivity", s, ("calibration", "heading", "declination", "map_matching", "bias_deg",
                                    "noise_deg", "noise_seeds"))
    skw: dict[str, Any] = {}
    if "calibration" in s:
        skw["calibration"] = _one(where, "sensitivity.calibration", s["calibration"], METHODS, str)
    if "heading" in s:
        skw["heading"] = _one(where, "sensitivity.heading", s["heading"], heads, str)
    for key in ("declination", "map_matching"):
        if key in s:
            skw[key] = _one(where, f"sensitivity.{key}", s[key], None, bool)
    if "bias_deg" in s:
        skw["bias_deg"] = _numbers(where, "sensitivity.bias_deg", s["bias_deg"], -45.0, 45.0)
        if len(set(skw["bias_deg"])) < 2:
            raise ConfigError(f"{where}: sensitivity.bias_deg: expected at least two biases, found {_show(s['bias_deg'])}")
    if "noise_deg" in s:
        skw["noise_deg"] = _numbers(where, "sensitivity.noise_deg", s["noise_deg"], 0.0, 90.0)
    if "noise_seeds" in s:
        skw["noise_seeds"] = _whole(where, "sensitivity.noise_seeds", s["noise_seeds"], 1, 100)
    return StudyConfig(**kw, sensitivity=SensitivityConfig(**skw))

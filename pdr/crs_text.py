"""Which CRS strings may reach PROJ: a check of the text alone, before pyproj sees it.

A shared service below every stage (it imports nothing of pdr but :mod:`pdr.errors`): the
floor-plan reader (:mod:`pdr.floorplan.crs`, a plan's ``"crs"``) and the heading reference
(``HeadingReference.for_place(crs=...)``) both check a CRS string here, once; both take the
meridian convergence of a projected CRS from :func:`meridian_convergence_deg` (pyproj).

PROJ acts on what it is given: ``+init=/etc/passwd:root`` makes it open that file,
``+init=/dev/stdin:x`` blocks on the terminal, a path or a grid-file name is read. So only
these are accepted, judged on the text, unparsed:

- an authority code, ``"EPSG:32652"`` (letters, a colon, digits), or its OGC URN
  ``"urn:ogc:def:crs:EPSG::32652"``;
- WKT (``PROJCRS[...``, ``PROJCS[...``, ...) or PROJJSON (a JSON object), at most
  :data:`CRS_MAX_CHARS` characters, with no PROJ string (``+proj``, ``init=``) or file
  name (``.tif``, ``.gtx``, ``@grid``...) inside.

A PROJ string, a path or anything else is refused without reaching PROJ.

Examples
--------
>>> crs_text_ok("EPSG:32652"), crs_text_ok("+init=/etc/passwd:root"), crs_text_ok("/etc/passwd")
(True, False, False)
>>> check_crs_text(" EPSG:5186 ", "crs")
'EPSG:5186'
"""

from __future__ import annotations

import json
import re

import numpy as np

from pdr.errors import ConfigError, PdrInputError

__all__ = ["CRS_ACCEPTED", "CRS_MAX_CHARS", "crs_text_ok", "crs_text_kind", "show_crs", "check_crs_text",
           "meridian_convergence_deg"]

#: What a CRS string may be, in words (for "expected ..." messages).
CRS_ACCEPTED = ("an authority code such as \"EPSG:32652\" (or its urn:ogc:def:crs URN), WKT, or PROJJSON "
                "(a JSON object)")
#: Longest WKT/PROJJSON accepted, characters.
CRS_MAX_CHARS = 100_000

_AUTHORITY = re.compile(r"[A-Za-z]+:\d+")
_URN = re.compile(r"urn:ogc:def:crs:[A-Za-z]+:[0-9.]*:\d+", re.IGNORECASE)
_WKT = re.compile(r"(PROJCRS|PROJCS|PROJECTEDCRS|COMPOUNDCRS|COMPD_CS|GEOGCRS|GEOGCS|GEODCRS|BASEGEOGCRS)\s*[\[(]",
                  re.IGNORECASE)
#: Text PROJ would act on inside WKT/PROJJSON: an embedded PROJ string (``+init=`` opens files), a grid file.
_EMBEDDED = re.compile(r"init\s*=|\+proj|proj-based|\bproj4\b|gridfile|parameter_?file|\.gtx|\.tif|\.gsb|"
                       r"\.byn|@", re.IGNORECASE)


def show_crs(value: str) -> str:
    """``repr`` of a CRS string for a message, cut to 80 characters (a WKT can be long)."""
    return repr(value if len(value) <= 80 else value[:77] + "...")


def crs_text_ok(value: str) -> bool:
    """Whether ``value`` (already stripped) is an authority code, a CRS URN, WKT or PROJJSON with no PROJ string or file inside.

    Parameters
    ----------
    value : str
        The CRS text.

    Returns
    -------
    bool
        True when it may be handed to PROJ.
    """
    if _AUTHORITY.fullmatch(value) or _URN.fullmatch(value):
        return True
    if len(value) > CRS_MAX_CHARS or _EMBEDDED.search(value):
        return False
    if _WKT.match(value):
        return True
    if value.startswith("{"):
        try:
            obj = json.loads(value)
        except (ValueError, RecursionError):
            return False
        return isinstance(obj, dict)
    return False


def crs_text_kind(value: str) -> str:
    """A few words on what a refused CRS string looks like (the "found ..." of a message)."""
    low = value.lower()
    if "+init" in low or "init=" in low:
        return "a PROJ string with +init= (PROJ would open a file)"
    if value.lstrip().startswith("+") or "+proj" in low:
        return "a PROJ string"
    if len(value) > CRS_MAX_CHARS:
        return f"{len(value)} characters (at most {CRS_MAX_CHARS})"
    if _EMBEDDED.search(value):
        return "text naming a PROJ string or a file"
    if "/" in value or "\\" in value:
        return "a path"
    return "something else"


def check_crs_text(value: str, what: str, error: type[PdrInputError] = ConfigError) -> str:
    """``value`` stripped, when it may reach PROJ; else ``error`` naming what was expected and found.

    Parameters
    ----------
    value : str
        The CRS text (an authority code, URN, WKT or PROJJSON; see the module docstring).
    what : str
        What it is, at the start of the message: ``"crs"``, ``"plan.json: 'crs'"``.
    error : PdrInputError subclass
        The exception raised (:class:`~pdr.errors.ConfigError`; the floor-plan reader
        raises :class:`~pdr.errors.FloorPlanError`).

    Returns
    -------
    str
        The stripped text.

    Raises
    ------
    error
        ``"<what> '<value>': expected an authority code such as "EPSG:32652" ..., found a PROJ
        string with +init= (PROJ would open a file) (not passed to PROJ)"``; also for a value
        that is not a non-empty string.
    """
    if not isinstance(value, str) or not value.strip():
        raise error(f"{what}: expected {CRS_ACCEPTED}, found {value!r}")
    value = value.strip()
    if not crs_text_ok(value):
        raise error(f"{what} {show_crs(value)}: expected {CRS_ACCEPTED}, found {crs_text_kind(value)} "
                    f"(not passed to PROJ)")
    return value


def meridian_convergence_deg(lat_deg: float | np.ndarray, lon_deg: float | np.ndarray, crs: str | int) -> np.ndarray:
    """Meridian (grid) convergence of a projected CRS at a place, degrees (pyproj's sign).

    Positive when grid north lies clockwise (east) of true north.

    Parameters
    ----------
    lat_deg, lon_deg : float or arrays, WGS84 degrees.
    crs : str or int
        An EPSG code (``5186``) or a CRS string checked by :func:`pdr.crs_text.check_crs_text`:
        an authority code (``"EPSG:32652"``), its OGC URN, WKT or PROJJSON. A PROJ string
        (``+init=`` makes PROJ open a file) or a path is refused before PROJ sees it.

    Raises
    ------
    ConfigError
        The CRS is refused by its text, unknown, or not a projection.
    """
    if isinstance(crs, int) and not isinstance(crs, bool):
        crs = f"EPSG:{crs}"
    elif isinstance(crs, str):
        crs = check_crs_text(crs, "crs")
    else:
        raise ConfigError(f"crs: expected an EPSG code (int) or {CRS_ACCEPTED}, found {type(crs).__name__} {crs!r}")
    import pyproj

    try:
        proj = pyproj.Proj(crs)
    except pyproj.exceptions.CRSError as e:
        raise ConfigError(f"crs {crs!r}: expected a projected coordinate system, found an error: {e}") from None
    if not proj.crs.is_projected:
        raise ConfigError(f"crs {crs!r}: expected a projected coordinate system, found {proj.crs.type_name}")
    f = proj.get_factors(np.asarray(lon_deg, dtype=np.float64), np.asarray(lat_deg, dtype=np.float64))
    return np.asarray(f.meridian_convergence, dtype=np.float64)

"""The floor plan a recording brings along (its place for the magnetic model: :func:`pdr.heading.estimate.resolve_place`)."""

from __future__ import annotations

import math

__all__ = ["resolve_map", "recorded_map_north_deg", "named_plan", "carried_plan"]


def resolve_map(trace, trace_path=None) -> tuple[str | None, str | None]:
    """The floor plan a trace brings along: ``(map path, level)`` or ``(None, None)``.

    A Microsoft trace: its floor's ``geojson_map.json`` beside the path folder
    (:func:`pdr.floorplan.find_microsoft_map`); a simulated walk: the shipped
    plan it records (``metadata.extra["map_file"]``, in :func:`pdr.resources.maps_dir`),
    on its level. Used by ``pdr track/evaluate/profile`` and ``pdr demo`` alike.
    """
    md = trace.metadata
    if md.source_format == "microsoft":
        from pdr.floorplan import find_microsoft_map

        found = find_microsoft_map(trace_path if trace_path is not None else md.path)
        return (str(found), None) if found else (None, None)
    name = md.extra.get("map_file")
    if name and isinstance(name, str):
        from pathlib import Path

        from pdr.resources import maps_dir

        # a trace may name only a shipped plan, by its name inside the maps folder: never an
        # absolute path, '..', a device or the folder itself (a file is untrusted; any other plan
        # comes from --map)
        root = maps_dir().resolve()
        try:
            cand = (root / name).resolve()
            inside = (not Path(name).is_absolute() and ".." not in Path(name).parts and cand != root
                      and cand.is_relative_to(root))
        except (OSError, ValueError):
            inside = False
        if inside and (cand.is_file() or (cand.is_dir() and cand.suffix == ".imdf")):
            level = md.extra.get("level_id") if isinstance(md.extra.get("level_id"), str) else None
            return str(cand), level or md.floor_name or None
    return None, None


def named_plan(trace) -> str | None:  # noqa: ANN001
    """The plan a recording says it was made on (a simulated walk's ``map_file``), or None: for messages only.

    Never opened unless it is a shipped plan (:func:`resolve_map`): a path inside a file is not a
    path the user named.
    """
    name = trace.metadata.extra.get("map_file")
    return name if isinstance(name, str) and name else None


def recorded_map_north_deg(trace) -> float | None:  # noqa: ANN001
    """The map north a simulated walk was made in (``metadata.extra["map_north_deg"]``), deg, or None.

    With no plan at hand, the pipeline turns the heading into that grid, so the walk scores in the
    frame of its own truth (which is in the plan's metres) and says so.
    """
    md = trace.metadata
    v = md.extra.get("map_north_deg") if md.source_format == "simulated" else None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not -360.0 <= v <= 360.0:
        return None
    return float(v)


def carried_plan(trace) -> tuple[bytes, str, str | None] | None:  # noqa: ANN001
    """The plan a recording carries inside its file (a simulated walk's ``map_geojson``): (bytes, name, level).

    None when it carries none, or when the text is not the one its ``map_sha256`` was taken of
    (an edited file: its plan is not trusted to be the one walked on).
    """
    import hashlib

    extra = trace.metadata.extra
    text, digest = extra.get("map_geojson"), extra.get("map_sha256")
    if not isinstance(text, str) or not text or not isinstance(digest, str):
        return None
    data = text.encode("utf-8")
    if hashlib.sha256(data).hexdigest() != digest.lower():
        return None
    name = named_plan(trace) or "plan.geojson"
    level = extra.get("level_id") if isinstance(extra.get("level_id"), str) else None
    return data, name, level or trace.metadata.floor_name or None

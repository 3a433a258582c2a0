"""What calibration data the study's walks hold, by kind (tumble, flat turn, walk corners, a named window, a recording)."""

from __future__ import annotations

from collections.abc import Sequence

from pdr.study.run import TraceStudy

__all__ = ["calibration_data_kinds"]

_KINDS = {"tumble": "tumble", "flat-turn": "flat turn", "walk-corners": "walk corners", "window": "named window",
          "recording": "calibration recording"}


def _data_kinds(r: TraceStudy) -> set[str]:
    """The kinds of calibration data in a walk: from its ``calibration_data`` line, else the fits' windows."""
    line = getattr(r, "calibration_data", None) or ""
    wins = [w for info in r.calibration.values() if isinstance(w := info.get("window"), dict)]
    ks = {"recording"} if any(w.get("source") for w in wins) else set()
    if not line:
        return ks | {w.get("kind") for w in wins if w.get("kind") != "walk"}
    for part in line.split(";"):
        p = part.strip().lower()
        if p.startswith(("tumble", "figure-eight")):
            ks.add("tumble")
        elif p.startswith("flat turn"):
            ks.add("flat-turn")
        elif p.startswith("window"):
            ks.add("window")
        if "corners" in p:
            ks.add("walk-corners")
    return ks


def calibration_data_kinds(results: Sequence[TraceStudy]) -> dict:
    """What calibration data the walks hold: per walk, counts by kind, and the notes (each said once)."""
    kinds = dict.fromkeys([*_KINDS.values(), "none"], 0)
    walks = []
    notes: dict[str, dict] = {}
    for r in results:
        ks = _data_kinds(r)
        for k, name in _KINDS.items():
            kinds[name] += k in ks
        kinds["none"] += not ks & {"tumble", "flat-turn", "window", "recording"}
        walks.append({"path": r.path, "group": r.group, "calibration_data": getattr(r, "calibration_data", None) or None})
        for c, info in r.calibration.items():
            if info.get("note"):
                n = notes.setdefault(info["note"], {"note": info["note"], "walks": set(), "methods": []})
                n["walks"].add(r.path)
                if c not in n["methods"]:
                    n["methods"].append(c)
    return {"kinds": kinds, "walks": walks,
            "notes": [{**n, "walks": len(n["walks"])} for n in sorted(notes.values(), key=lambda n: -len(n["walks"]))]}

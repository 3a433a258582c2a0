"""A live session's track as GeoJSON, the way ``pdr track --output-format geojson`` writes a track.

On a georeferenced plan the track is WGS84 lon/lat (RFC 7946), as ``pdr track`` writes it. Without
one ``pdr track`` refuses GeoJSON (map metres would be read as degrees); a live page still wants
the track, so here it is a FeatureCollection in map metres whose properties say so
(``"coordinates": "map metres"``, and a note): a reader that assumes lon/lat is told it must not.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["track_feature_collection"]


def track_feature_collection(session: Any, plan: Any = None) -> dict:
    """The committed track of ``session`` (:class:`pdr.serve.session.Session`) as a FeatureCollection."""
    xy = np.asarray(session.track, dtype=np.float64).reshape(-1, 2)
    props: dict[str, Any] = {"kind": "track", "session": session.id, "device_id": session.device_id,
                             "heading_reference": session.heading_reference, "steps": len(xy) - 1}
    if plan is not None and getattr(plan, "georeferenced", False):
        lon, lat = plan.xy_to_lonlat(xy[:, 0], xy[:, 1])
        coords = [[float(a), float(b)] for a, b in zip(np.atleast_1d(lon), np.atleast_1d(lat), strict=True)]
        props["coordinates"] = "lon/lat (WGS84)"
    else:
        coords = xy.tolist()
        props["coordinates"] = "map metres"
        props["note"] = ("no georeferenced plan: x, y are map metres (x right, y up on the plan), not WGS84 "
                         "lon/lat as RFC 7946 wants")
    if len(coords) < 2:
        geom = {"type": "Point", "coordinates": coords[0]}
        props.update(kind="start", note_steps="no steps yet: the track is its start point")
    else:
        geom = {"type": "LineString", "coordinates": coords}
    feats = [{"type": "Feature", "geometry": geom, "properties": props}]
    for i, t in enumerate(session.step_times_s):
        feats.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": coords[i + 1]},
                      "properties": {"kind": "step", "t_s": t, "x_m": float(xy[i + 1, 0]), "y_m": float(xy[i + 1, 1]),
                                     "heading_deg": float(np.degrees(session.step_headings_rad[i]) % 360.0),
                                     "stride_m": session.step_strides_m[i]}})
    return {"type": "FeatureCollection", "features": feats}

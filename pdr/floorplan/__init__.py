"""Floor plans in map metres: walkable area, walls, doors, north angle and place.

Map frame (DESIGN.md): metres, x to the right, y up on the drawing; ``map_north_deg`` is the
true azimuth of the map's +y axis (map heading = true heading − map_north_deg).

Read with :func:`load_floorplan` (Microsoft Indoor Location ``geojson_map.json``, IMDF folders or
zips, pdr's GeoJSON schema in metres, lon/lat or a projected CRS (``"crs"``, +y = grid north));
:func:`find_microsoft_map` finds the map beside a Microsoft trace. :meth:`FloorPlan.crossings`
tells which steps of a track cross a wall. A venue's levels (:class:`Level`: id, ordinal, name)
are in ``FloorPlan.level_info``; ``load_floorplan(..., level=)`` takes any of them
(pdr/floorplan/levels.py has the rules for repeated names and levels with nothing walkable).
"""

from pdr.floorplan.frame import EARTH_RADIUS_M, MapFrame
from pdr.floorplan.levels import Level
from pdr.floorplan.model import Column, Door, FloorPlan, Room, segments_of
from pdr.floorplan.readers import find_microsoft_map, floorplan_from_bytes, load_floorplan
from pdr.floorplan.venue import Venue, load_venue

__all__ = [
    "EARTH_RADIUS_M",
    "Column",
    "Door",
    "FloorPlan",
    "Level",
    "MapFrame",
    "Room",
    "Venue",
    "find_microsoft_map",
    "load_floorplan",
    "floorplan_from_bytes",
    "load_venue",
    "segments_of",
]

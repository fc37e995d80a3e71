"""Loading a Lanelet2 map: INTERACTION's (lat/lon around 0, 0) and Autoware's (``local_x`` / ``local_y``).

Where a map's coordinates come from (``projector``, :data:`MAP_PROJECTORS`):

* ``utm``: every node's lat/lon projected with ``UtmProjector(Origin(lat, lon))``. The INTERACTION
  maps are local metric coordinates encoded as lat/lon around (0, 0): origin (0, 0) gives them back.
* ``local``: every node's ``local_x`` / ``local_y`` tags, as Autoware's lanelet2 extension does for
  its maps (Vector Map Builder writes real lat/lon plus these tags, and the MGRS code; Autoware's
  tracker publishes objects in exactly these local coordinates, the ``map`` frame). A node without
  them is an error.
* ``auto`` (default): ``local`` when every node carries both tags, ``utm`` when none does; a map in
  which only some do is refused (its two halves would be kilometres apart).

The height stays Lanelet2's (``ele``). With ``local``, the map is built anew from the re-placed
primitives, so that its spatial index (which the routing graph's conflict and adjacency queries
use) is built on the local coordinates, not on the projected ones.

A ``.bin`` file is Lanelet2's binary format (boost serialization of the whole map, coordinates as
they were at writing; what Autoware's ``LaneletMapBin`` message carries): loaded as it is, no
projection and no tags applied.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

#: Where map coordinates come from (module docstring).
MAP_PROJECTORS = ("auto", "local", "utm")
#: Autoware's tags of a node's local metric coordinates (and of its MGRS grid square).
LOCAL_X, LOCAL_Y, MGRS_CODE = "local_x", "local_y", "mgrs_code"
#: Lanelet2's parse errors named in a MapError (a map projected wrongly has one per node).
MAX_ERRORS_SHOWN = 10


class MapError(ValueError):
    """A Lanelet2 map cannot be loaded; the message names the file and gives Lanelet2's own error text."""

    user_facing = True


@dataclass(frozen=True)
class MapCoordinates:
    """How a loaded map was placed: ``projector`` ``local`` or ``utm`` (with its ``origin``), or ``bin``."""

    projector: str
    origin: tuple[float, float] = (0.0, 0.0)
    #: The MGRS grid codes the nodes name (``mgrs_code`` tags), sorted; empty if none.
    mgrs_codes: tuple[str, ...] = ()

    def describe(self) -> str:
        """One phrase for a log line, e.g. ``local_x/local_y (MGRS 54SUE)`` or ``UTM at origin (0, 0)``."""
        if self.projector == "local":
            return "local_x/local_y" + (f" (MGRS {', '.join(self.mgrs_codes)})" if self.mgrs_codes else "")
        if self.projector == "bin":
            return "binary map (coordinates as written)"
        return f"UTM at origin ({self.origin[0]:g}, {self.origin[1]:g})"


def _check_file(p: Path) -> None:
    if not str(p) or str(p) == ".":
        raise MapError("no map given (map_file is empty): pass the Lanelet2 map, e.g. map_file:=lanelet2_map.osm")
    if not p.exists():
        raise MapError(f"{p}: map file does not exist")
    if not p.is_file():
        raise MapError(f"{p}: not a file")
    if not os.access(p, os.R_OK):
        raise MapError(f"{p}: map file is not readable")
    if p.suffix.lower() not in (".osm", ".bin"):
        raise MapError(f"{p}: not a Lanelet2 map (expected a .osm or .bin file)")


def _scan_nodes(p: Path) -> tuple[int, int, tuple[float, float] | None]:
    """(nodes, nodes with both local tags, the first node's (lat, lon)) of an OSM file, read as XML."""
    import xml.etree.ElementTree as ET

    nodes = tagged = 0
    first = None
    try:
        for _, elem in ET.iterparse(p, events=("end",)):
            if elem.tag == "node":
                nodes += 1
                keys = {t.get("k") for t in elem.iter("tag")}
                tagged += LOCAL_X in keys and LOCAL_Y in keys
                if first is None:
                    try:
                        first = (float(elem.get("lat")), float(elem.get("lon")))
                    except (TypeError, ValueError):
                        pass
                elem.clear()
            elif elem.tag in ("way", "relation"):
                elem.clear()
    except ET.ParseError:
        return 0, 0, None  # not XML: Lanelet2's own parser names the problem
    return nodes, tagged, first


def _use_local_tags(p: Path, projector: str, nodes: int, tagged: int) -> bool:
    """Whether the nodes' ``local_x`` / ``local_y`` are used (``projector`` auto / local); MapError if mixed."""
    if projector == "utm":
        return False
    if nodes and tagged == nodes:
        return True
    if projector == "local":
        raise MapError(f"{p}: map_projector is 'local' but {nodes - tagged} of {nodes} nodes carry no "
                       f"{LOCAL_X} / {LOCAL_Y} tags")
    if tagged:
        raise MapError(f"{p}: {tagged} of {nodes} nodes carry {LOCAL_X} / {LOCAL_Y} tags, the others not: "
                       "fix the map, or set map_projector to 'utm' to ignore the tags")
    return False


def _relocated(lanelet_map: object) -> tuple[object, tuple[str, ...]]:
    """The map with every point moved to its ``local_x`` / ``local_y`` and rebuilt (fresh spatial index)."""
    import lanelet2.core

    codes = set()
    for q in lanelet_map.pointLayer:  # type: ignore[attr-defined]
        attrs = q.attributes
        q.x, q.y = float(attrs[LOCAL_X]), float(attrs[LOCAL_Y])
        if MGRS_CODE in attrs:
            codes.add(str(attrs[MGRS_CODE]))
    fresh = lanelet2.core.LaneletMap()
    for layer in ("laneletLayer", "areaLayer", "regulatoryElementLayer", "lineStringLayer", "polygonLayer",
                  "pointLayer"):
        known = getattr(fresh, layer)
        for prim in getattr(lanelet_map, layer):
            if prim.id not in known:  # a lanelet brings its bounds, rules and points along
                fresh.add(prim)
    return fresh, tuple(sorted(codes))


def load_map_with_coordinates(
    path: str | os.PathLike[str],
    origin: tuple[float, float] = (0.0, 0.0),
    *,
    strict: bool = True,
    projector: str = "auto",
) -> tuple[object, MapCoordinates]:
    """(the :class:`lanelet2.core.LaneletMap` in ``path``, how it was placed): module docstring.

    Parsing uses ``lanelet2.io.loadRobust`` so that Lanelet2's parser errors are reported.  With
    ``strict`` (default) any parser error raises :class:`MapError`; otherwise the (possibly incomplete)
    map is returned.  A missing or unreadable file, or a map without lanelets, always raises.
    """
    import lanelet2.io
    from lanelet2.projection import UtmProjector

    p = Path(path)
    _check_file(p)
    if projector not in MAP_PROJECTORS:
        raise MapError(f"{p}: map projector must be one of {', '.join(MAP_PROJECTORS)}, got {projector!r}")
    try:
        lat, lon = (float(v) for v in origin)
    except (TypeError, ValueError) as exc:
        raise MapError(f"{p}: origin must be (lat, lon), got {origin!r}") from exc
    binary = p.suffix.lower() == ".bin"
    local = False
    load_origin = (lat, lon)
    if not binary:
        nodes, tagged, first = _scan_nodes(p)
        local = _use_local_tags(p, projector, nodes, tagged)
        if local and first is not None:
            # the lat/lon are only parsed (then replaced): project them near where they are, as a UTM
            # projection 60 degrees off its zone's centre refuses the points
            load_origin = first
    try:
        result = lanelet2.io.loadRobust(str(p), UtmProjector(lanelet2.io.Origin(*load_origin)))
    except RuntimeError as exc:
        raise MapError(f"{p}: Lanelet2 could not load the map: {exc}") from exc
    lanelet_map, errors = result
    errors = [str(e).strip() for e in errors if str(e).strip()]
    if errors and strict:
        shown = errors[:MAX_ERRORS_SHOWN] + ([f"... and {len(errors) - MAX_ERRORS_SHOWN} more"]
                                             if len(errors) > MAX_ERRORS_SHOWN else [])
        raise MapError(f"{p}: Lanelet2 reported {len(errors)} parse error line(s):\n  " + "\n  ".join(shown))
    if len(lanelet_map.laneletLayer) == 0:
        raise MapError(f"{p}: the map contains no lanelets")
    if binary:
        return lanelet_map, MapCoordinates("bin")
    if local:
        lanelet_map, codes = _relocated(lanelet_map)
        return lanelet_map, MapCoordinates("local", mgrs_codes=codes)
    return lanelet_map, MapCoordinates("utm", (lat, lon))


def load_lanelet_map(path: str | os.PathLike[str], origin: tuple[float, float] = (0.0, 0.0), *, strict: bool = True,
                     projector: str = "auto"):
    """The :class:`lanelet2.core.LaneletMap` in ``path`` (:func:`load_map_with_coordinates` without the placement)."""
    return load_map_with_coordinates(path, origin, strict=strict, projector=projector)[0]

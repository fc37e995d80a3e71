"""Loading a Lanelet2 OSM map with a configurable projection origin.

The INTERACTION maps are in local metric coordinates encoded as lat/lon around (0, 0), so they are
loaded with ``UtmProjector(Origin(0, 0))`` (the default here).
"""

from __future__ import annotations

import os
from pathlib import Path


class MapError(ValueError):
    """A Lanelet2 map cannot be loaded; the message names the file and gives Lanelet2's own error text."""

    user_facing = True


def load_lanelet_map(path: str | os.PathLike[str], origin: tuple[float, float] = (0.0, 0.0), *, strict: bool = True):
    """The :class:`lanelet2.core.LaneletMap` in ``path``, projected with ``UtmProjector(Origin(lat, lon))``.

    Parsing uses ``lanelet2.io.loadRobust`` so that Lanelet2's parser errors are reported.  With
    ``strict`` (default) any parser error raises :class:`MapError`; otherwise the (possibly incomplete)
    map is returned.  A missing or unreadable file, or a map without lanelets, always raises.
    """
    import lanelet2.io
    from lanelet2.projection import UtmProjector

    p = Path(path)
    if not p.exists():
        raise MapError(f"{p}: map file does not exist")
    if not p.is_file():
        raise MapError(f"{p}: not a file")
    if not os.access(p, os.R_OK):
        raise MapError(f"{p}: map file is not readable")
    if p.suffix.lower() not in (".osm", ".bin"):
        raise MapError(f"{p}: not a Lanelet2 map (expected a .osm or .bin file)")
    try:
        lat, lon = (float(v) for v in origin)
    except (TypeError, ValueError) as exc:
        raise MapError(f"{p}: origin must be (lat, lon), got {origin!r}") from exc
    try:
        result = lanelet2.io.loadRobust(str(p), UtmProjector(lanelet2.io.Origin(lat, lon)))
    except RuntimeError as exc:
        raise MapError(f"{p}: Lanelet2 could not load the map: {exc}") from exc
    lanelet_map, errors = result
    errors = [str(e).strip() for e in errors if str(e).strip()]
    if errors and strict:
        raise MapError(f"{p}: Lanelet2 reported {len(errors)} parse error line(s):\n  " + "\n  ".join(errors))
    if len(lanelet_map.laneletLayer) == 0:
        raise MapError(f"{p}: the map contains no lanelets")
    return lanelet_map

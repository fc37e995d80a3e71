"""Test support: a Lanelet2 map rewritten in Autoware's format (real lat/lon, local_x / local_y, MGRS code).

:func:`autoware_copy` places a map given in INTERACTION's convention (metric coordinates as lat/lon
around 0, 0) at a real place: each node's metric (x, y) is taken as an offset from ``origin``
(lat, lon) in UTM; its new lat/lon is that point's, and its ``local_x`` / ``local_y`` are its UTM
coordinates inside the origin's 100 km MGRS square, as Vector Map Builder writes them, with the
square's ``mgrs_code`` (e.g. ``54SUE``). Autoware's tracker publishes objects in those local
coordinates: a track (x, y) of the original is at (x, y) + :attr:`AutowareMap.offset` on the copy.
Usable by hand on any INTERACTION map (``python -c "import sys; sys.path.insert(0, 'test');
from autoware_maps import autoware_copy; print(autoware_copy('IN.osm', 'OUT.osm'))"``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

#: Tokyo, Nishi-Shinjuku: in MGRS square 54SUE, the square of Autoware's sample maps.
SHINJUKU = (35.6895, 139.6917)
_BANDS = "CDEFGHJKLMNPQRSTUVWX"
_COLUMNS = ("STUVWXYZ", "ABCDEFGH", "JKLMNPQR")  # by UTM zone % 3
_ROWS = "ABCDEFGHJKLMNPQRSTUV"


@dataclass(frozen=True)
class AutowareMap:
    """The copy: its file, its MGRS square, and where the original's (0, 0) is in its local frame."""

    path: Path
    mgrs_code: str
    offset: tuple[float, float]


def mgrs_square(lat: float, lon: float, easting: float, northing: float) -> str:
    """The MGRS grid zone and 100 km square of a point (its UTM easting / northing), e.g. ``54SUE``."""
    zone = int((lon + 180.0) // 6.0) + 1
    band = _BANDS[min(int((lat + 80.0) // 8.0), len(_BANDS) - 1)]
    column = _COLUMNS[zone % 3][int(easting // 100_000) - 1]
    row = _ROWS[(int(northing // 100_000) + (5 if zone % 2 == 0 else 0)) % 20]
    return f"{zone}{band}{column}{row}"


def autoware_copy(src: str | Path, dst: str | Path, origin: tuple[float, float] = SHINJUKU) -> AutowareMap:
    """Write ``src`` (INTERACTION convention) to ``dst`` in Autoware's format at ``origin`` (module docstring)."""
    import lanelet2.io
    from lanelet2.core import BasicPoint3d, GPSPoint
    from lanelet2.projection import UtmProjector

    interaction = UtmProjector(lanelet2.io.Origin(0.0, 0.0))
    absolute = UtmProjector(lanelet2.io.Origin(*origin), False, False)  # no offset: UTM easting / northing
    o = absolute.forward(GPSPoint(origin[0], origin[1], 0.0))
    e0, n0 = float(o.x), float(o.y)
    code = mgrs_square(origin[0], origin[1], e0, n0)
    square_e, square_n = math.floor(e0 / 100_000) * 100_000, math.floor(n0 / 100_000) * 100_000
    tree = ET.parse(src)
    for node in tree.getroot().iter("node"):
        xy = interaction.forward(GPSPoint(float(node.get("lat")), float(node.get("lon")), 0.0))
        e, n = e0 + float(xy.x), n0 + float(xy.y)
        gps = absolute.reverse(BasicPoint3d(e, n, 0.0))
        node.set("lat", repr(float(gps.lat)))
        node.set("lon", repr(float(gps.lon)))
        for k in ("local_x", "local_y", "mgrs_code", "ele"):
            for tag in [t for t in node.findall("tag") if t.get("k") == k]:
                node.remove(tag)
        for k, v in (("local_x", repr(e - square_e)), ("local_y", repr(n - square_n)), ("mgrs_code", code),
                     ("ele", "0.0")):
            ET.SubElement(node, "tag", k=k, v=v)
    tree.write(dst, encoding="utf-8", xml_declaration=True)
    return AutowareMap(Path(dst), code, (e0 - square_e, n0 - square_n))

"""The conflict zones of a map file, cached on disk between processes (issue 20).

Building the zones of a map (routes, conflict points, smoothing) takes ~0.3-1.5 s per process and
gives the same zones every time for the same map, options and code.  :class:`SceneCache` keeps them
in the user's cache directory, keyed by

* the SHA-256 of the map file's bytes (a changed map is a new key; its path plays no part),
* how it is loaded and built (origin, projector, the options of ``conflicts_from_map``),
* the code version: the package version, this cache's format and the bytes of every module of
  ``cpt_predictor.scene`` (a changed zone builder is a new key) and the numpy version.

An entry holds plain data (arrays, numbers, strings): each zone's paths as their cleaned vertices,
rebuilt with :class:`ReferencePath` (no resampling: the same arrays bit for bit), the map's
:class:`MapCoordinates`, and the warnings the build gave, which a hit warns again.  An entry that
cannot be read is rebuilt; a cache directory that cannot be written is skipped (the zones are built
as without a cache).

Where: ``$CPT_PREDICTOR_CACHE`` (a directory; ``off`` or an empty value turns the cache off), else
``$XDG_CACHE_HOME/cpt_predictor``, else ``~/.cache/cpt_predictor``; entries under ``scenes/``.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import os
import pickle
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cpt_predictor import __version__
from cpt_predictor.scene.conflicts import ConflictZone
from cpt_predictor.scene.map_loading import MapCoordinates
from cpt_predictor.scene.reference_path import ReferencePath
from cpt_predictor.scene.routes import PathExit

CACHE_ENV = "CPT_PREDICTOR_CACHE"
FORMAT = 2  # of an entry; part of the key (2: the circulating paths' exits)


def cache_directory() -> Path | None:
    """Where entries go (``scenes/`` under it), or None when ``$CPT_PREDICTOR_CACHE`` turns the cache off."""
    env = os.environ.get(CACHE_ENV)
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "no", "false") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cpt_predictor"


@functools.cache
def code_version() -> str:
    """SHA-256 (hex) of what builds zones: the package version, the format, numpy's version, the scene modules."""
    h = hashlib.sha256(f"{__version__}/{FORMAT}/{np.__version__}".encode())
    for src in sorted(Path(__file__).resolve().parent.glob("*.py")):
        h.update(src.name.encode())
        h.update(src.read_bytes())
    return h.hexdigest()


def _path_record(path: ReferencePath) -> dict[str, object]:
    return {"xy": np.array(path.xy), "s_origin": path.s_origin, "name": path.name,
            "lanelet_ids": tuple(path.lanelet_ids), "half_width": path.half_width}


def _path_of(rec: dict) -> ReferencePath:
    # the vertices are already cleaned and densified: max_spacing inf keeps them as they are
    return ReferencePath(rec["xy"], s_origin=rec["s_origin"], name=rec["name"], lanelet_ids=rec["lanelet_ids"],
                         max_spacing=np.inf, half_width=rec["half_width"])


def zone_record(zone: ConflictZone) -> dict[str, object]:
    """A zone as plain data (:func:`zone_of_record` gives it back)."""
    return {"id": zone.id, "merging": _path_record(zone.merging), "circulating": _path_record(zone.circulating),
            "point": np.array(zone.point), "stop_line_s": zone.stop_line_s, "rule_id": zone.rule_id,
            "kind": zone.kind,
            "circulating_exits": [{"s": e.s, "lanelet_id": e.lanelet_id, "s_profile": np.array(e.s_profile),
                                   "d_profile": np.array(e.d_profile)} for e in zone.circulating_exits]}


def zone_of_record(rec: dict) -> ConflictZone:
    """The zone of :func:`zone_record`."""
    return ConflictZone(rec["id"], _path_of(rec["merging"]), _path_of(rec["circulating"]), rec["point"],
                        stop_line_s=rec["stop_line_s"], rule_id=rec["rule_id"], kind=rec["kind"],
                        circulating_exits=tuple(PathExit(**e) for e in rec["circulating_exits"]))


def _category_name(category: type[Warning]) -> str:
    return f"{category.__module__}:{category.__qualname__}"


def _category(name: str) -> type[Warning]:
    module, _, qualname = name.partition(":")
    try:
        obj: object = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        return UserWarning
    return obj if isinstance(obj, type) and issubclass(obj, Warning) else UserWarning


class SceneCache:
    """The cache entry of one map file built one way; :meth:`for_map` gives None when there is none to use."""

    def __init__(self, entry: Path) -> None:
        self.entry = entry

    @classmethod
    def for_map(cls, osm_path: str | os.PathLike[str], how: Sequence[object]) -> SceneCache | None:
        """The entry for the map file's current bytes built as ``how`` says (origin, projector, options).

        None when the cache is off or the file cannot be read (the map loader then names the problem).
        """
        root = cache_directory()
        if root is None:
            return None
        try:
            data = Path(osm_path).read_bytes()
        except OSError:
            return None
        h = hashlib.sha256(code_version().encode())
        h.update(repr(tuple(how)).encode())
        h.update(hashlib.sha256(data).digest())
        return cls(root / "scenes" / f"{h.hexdigest()}.pickle")

    def load(self) -> tuple[list[ConflictZone], MapCoordinates | None] | None:
        """The cached zones and coordinates, with the build's warnings warned again; None on a miss."""
        try:
            with open(self.entry, "rb") as f:
                doc = pickle.load(f)
            zones = [zone_of_record(r) for r in doc["zones"]]
            coords = doc["coordinates"]
            coordinates = None if coords is None else MapCoordinates(coords[0], tuple(coords[1]), tuple(coords[2]))
            caught = [(_category(c), str(m)) for c, m in doc["warnings"]]
        except FileNotFoundError:
            return None
        except Exception:  # noqa: BLE001 - an unreadable entry (truncated, other format) is rebuilt
            return None
        for category, message in caught:
            warnings.warn(message, category, stacklevel=3)
        return zones, coordinates

    def store(self, zones: Sequence[ConflictZone], coordinates: MapCoordinates | None,
              caught: Sequence[warnings.WarningMessage]) -> bool:
        """Write the entry atomically (a temporary file renamed); False if the directory cannot be written."""
        doc = {"zones": [zone_record(z) for z in zones],
               "coordinates": None if coordinates is None else (coordinates.projector, tuple(coordinates.origin),
                                                                tuple(coordinates.mgrs_codes)),
               "warnings": [(_category_name(w.category), str(w.message)) for w in caught]}
        try:
            self.entry.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.entry.parent, prefix=".tmp-", suffix=".pickle")
            try:
                with os.fdopen(fd, "wb") as f:
                    pickle.dump(doc, f, protocol=pickle.HIGHEST_PROTOCOL)
                os.replace(tmp, self.entry)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError:
            return False
        return True

"""Conflict zones from a YAML scene file: explicit lanelet-id sequences (with the map) or plain polylines.

The format is :func:`conflicts_from_yaml`'s; each zone is built by
:func:`~cpt_predictor.scene.conflicts.zone_from_polylines`, and every error names the file and the key.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cpt_predictor.scene.conflicts import (
    DEFAULT_SMOOTHING,
    ROLES,
    SCENE_KINDS,
    ConflictError,
    ConflictZone,
    zone_from_polylines,
)
from cpt_predictor.scene.lanelet_paths import LaneletPathError, chain_xy, lanelets_by_id


def conflicts_from_yaml(path: str | os.PathLike[str], lanelet_map=None) -> list[ConflictZone]:
    """Zones from a YAML file of explicit paths.

    Format::

        zones:
          - id: north_entry              # unique
            merging: {lanelets: [30011, 30016, 30015]}     # or {polyline: [[x, y], ...]}
            circulating: {polyline: [[0, 0], [10, 0], [20, 0]]}
            stop_line_s: -3.0            # optional, <= 0
            conflict_point: [x, y]       # optional; computed from the paths when absent
            smoothing: 2.0               # optional Gaussian smoothing (m); default 0 for polylines,
                                         # DEFAULT_SMOOTHING when a path comes from lanelets
            kind: junction               # optional: roundabout (default) or junction, the shipped model
                                         # that predicts the zone without one chosen

    Lanelet sequences need ``lanelet_map`` and must be consecutive (each centerline starts where the
    previous one ends).  Errors name the file and the key (``zones[1].merging.lanelets``).
    """
    import yaml

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConflictError(f"{p}: cannot read scene file: {exc}") from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConflictError(f"{p}: not valid YAML: {exc}") from exc
    return conflicts_from_dict(doc, lanelet_map, source=str(p))


def conflicts_from_dict(doc: object, lanelet_map=None, source: str = "<scene>") -> list[ConflictZone]:
    """Zones from the parsed YAML document of :func:`conflicts_from_yaml`."""
    if not isinstance(doc, Mapping) or "zones" not in doc:
        raise ConflictError(f"{source}: expected a mapping with a 'zones' list")
    unknown = set(doc) - {"zones", "map", "origin"}
    if unknown:
        raise ConflictError(f"{source}: unknown top-level key(s) {sorted(unknown)} (allowed: zones, map, origin)")
    zones_doc = doc["zones"]
    if not isinstance(zones_doc, list) or not zones_doc:
        raise ConflictError(f"{source}: 'zones' must be a non-empty list")
    zones: list[ConflictZone] = []
    seen: set[str] = set()
    for i, z in enumerate(zones_doc):
        key = f"zones[{i}]"
        if not isinstance(z, Mapping):
            raise ConflictError(f"{source}: {key} must be a mapping, got {type(z).__name__}")
        unknown = set(z) - {"id", "merging", "circulating", "stop_line_s", "conflict_point", "rule_id", "smoothing",
                            "kind"}
        if unknown:
            raise ConflictError(f"{source}: {key}: unknown key(s) {sorted(unknown)}")
        for req in ("id", "merging", "circulating"):
            if req not in z:
                raise ConflictError(f"{source}: {key}: missing key '{req}'")
        zid = z["id"]
        if not isinstance(zid, (str, int)) or isinstance(zid, bool) or str(zid) == "":
            raise ConflictError(f"{source}: {key}.id must be a non-empty string, got {zid!r}")
        zid = str(zid)
        if zid in seen:
            raise ConflictError(f"{source}: {key}.id {zid!r} is used twice")
        seen.add(zid)
        paths = {}
        for role in ROLES:
            paths[role] = _path_spec(z[role], f"{key}.{role}", source, lanelet_map)
        stop = z.get("stop_line_s")
        if stop is not None:
            if isinstance(stop, bool) or not isinstance(stop, (int, float)) or not np.isfinite(stop) or stop > 0:
                raise ConflictError(f"{source}: {key}.stop_line_s must be a number <= 0, got {stop!r}")
        cp = z.get("conflict_point")
        if cp is not None:
            cp = _xy_list(cp, f"{key}.conflict_point", source, single=True)
        smoothing = z.get("smoothing")
        if smoothing is None:
            smoothing = DEFAULT_SMOOTHING if (paths["merging"][1] or paths["circulating"][1]) else 0.0
        elif isinstance(smoothing, bool) or not isinstance(smoothing, (int, float)) or not 0 <= smoothing < 50:
            raise ConflictError(f"{source}: {key}.smoothing must be a number in [0, 50) m, got {smoothing!r}")
        rule = z.get("rule_id")
        if rule is not None and (isinstance(rule, bool) or not isinstance(rule, int)):
            raise ConflictError(f"{source}: {key}.rule_id must be an integer, got {rule!r}")
        kind = z.get("kind", "roundabout")
        if kind not in SCENE_KINDS:
            raise ConflictError(f"{source}: {key}.kind must be one of {list(SCENE_KINDS)}, got {kind!r}")
        try:
            zones.append(zone_from_polylines(
                zid, paths["merging"][0], paths["circulating"][0], conflict_xy=cp,
                stop_line_s=None if stop is None else float(stop), rule_id=rule,
                merging_lanelets=paths["merging"][1], circulating_lanelets=paths["circulating"][1],
                smoothing=float(smoothing), kind=kind,
            ))
        except ValueError as exc:
            raise ConflictError(f"{source}: {key}: {exc}") from exc
    return zones


def _path_spec(spec: object, key: str, source: str, lanelet_map) -> tuple[NDArray, tuple[int, ...]]:
    if not isinstance(spec, Mapping) or len(spec) != 1 or next(iter(spec)) not in ("lanelets", "polyline"):
        raise ConflictError(f"{source}: {key} must be a mapping with exactly one of 'lanelets' or 'polyline'")
    kind, value = next(iter(spec.items()))
    if kind == "polyline":
        xy = _xy_list(value, f"{key}.polyline", source)
        if len(np.unique(xy, axis=0)) < 2:
            raise ConflictError(f"{source}: {key}.polyline needs at least 2 distinct points")
        return xy, ()
    if lanelet_map is None:
        raise ConflictError(f"{source}: {key}.lanelets needs a Lanelet2 map (give the map path)")
    if not isinstance(value, list) or not value or not all(isinstance(v, int) and not isinstance(v, bool)
                                                           for v in value):
        raise ConflictError(f"{source}: {key}.lanelets must be a non-empty list of lanelet ids, got {value!r}")
    try:
        lanelets = lanelets_by_id(lanelet_map, value)
        return chain_xy(lanelets), tuple(value)
    except LaneletPathError as exc:
        raise ConflictError(f"{source}: {key}.lanelets: {exc}") from exc


def _xy_list(value: object, key: str, source: str, single: bool = False) -> NDArray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConflictError(f"{source}: {key} must be {'[x, y]' if single else 'a list of [x, y]'}: {exc}") from exc
    shape_ok = arr.shape == (2,) if single else (arr.ndim == 2 and arr.shape[1] == 2 and len(arr) >= 2)
    if not shape_ok:
        want = "[x, y]" if single else "a list of at least 2 [x, y] pairs"
        raise ConflictError(f"{source}: {key} must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConflictError(f"{source}: {key} contains a non-finite number")
    return arr

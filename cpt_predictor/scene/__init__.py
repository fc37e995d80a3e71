"""Scene geometry: Lanelet2 maps, reference paths, conflict zones, and path assignment (no ROS).

Public API (see the submodules):

* :func:`~cpt_predictor.scene.map_loading.load_lanelet_map`, :class:`~cpt_predictor.scene.map_loading.MapError`;
* :class:`~cpt_predictor.scene.reference_path.ReferencePath` (Frenet ``frenet``, ``point_at``, ``heading_at``);
* :class:`~cpt_predictor.scene.conflicts.ConflictZone`, ``conflicts_from_map`` (:mod:`~cpt_predictor.scene.map_zones`),
  ``conflicts_from_yaml`` (:mod:`~cpt_predictor.scene.zone_file`), ``conflict_point``
  (:mod:`~cpt_predictor.scene.conflict_geometry`);
* ``path_membership``, ``assign_along_track``, :class:`~cpt_predictor.scene.assignment.PathTracker`,
  ``assignment_conditions`` (what they and the batch trackers share);
* :class:`~cpt_predictor.scene.scene.Scene`, :class:`~cpt_predictor.scene.scene.SceneTracker`.
"""

from __future__ import annotations

import importlib

#: Where each public name lives; a name is imported when first used (PEP 562), so that a process that needs
#: only cached zones (``predict``) does not load Lanelet2 (issue 20).
_PUBLIC = {
    "AssignmentParams": "assignment",
    "PathTracker": "assignment",
    "assign_along_track": "assignment",
    "assignment_conditions": "assignment",
    "path_membership": "assignment",
    "conflict_point": "conflict_geometry",
    "ROLES": "conflicts",
    "ConflictError": "conflicts",
    "ConflictZone": "conflicts",
    "Role": "conflicts",
    "SceneWarning": "conflicts",
    "path_key": "conflicts",
    "MapError": "map_loading",
    "load_lanelet_map": "map_loading",
    "conflicts_from_map": "map_zones",
    "ReferencePath": "reference_path",
    "ReferencePathError": "reference_path",
    "Membership": "scene",
    "Scene": "scene",
    "SceneTracker": "scene",
    "conflicts_from_yaml": "zone_file",
}


def __getattr__(name: str) -> object:
    """A public name, imported from its submodule on first use."""
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


__all__ = [
    "ROLES",
    "AssignmentParams",
    "ConflictError",
    "ConflictZone",
    "MapError",
    "Membership",
    "PathTracker",
    "ReferencePath",
    "ReferencePathError",
    "Role",
    "Scene",
    "SceneTracker",
    "SceneWarning",
    "assign_along_track",
    "assignment_conditions",
    "conflict_point",
    "conflicts_from_map",
    "conflicts_from_yaml",
    "load_lanelet_map",
    "path_key",
    "path_membership",
]

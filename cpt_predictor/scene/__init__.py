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

from cpt_predictor.scene.assignment import (
    AssignmentParams,
    PathTracker,
    assign_along_track,
    assignment_conditions,
    path_membership,
)
from cpt_predictor.scene.conflict_geometry import conflict_point
from cpt_predictor.scene.conflicts import ROLES, ConflictError, ConflictZone, Role, SceneWarning, path_key
from cpt_predictor.scene.map_loading import MapError, load_lanelet_map
from cpt_predictor.scene.map_zones import conflicts_from_map
from cpt_predictor.scene.reference_path import ReferencePath, ReferencePathError
from cpt_predictor.scene.scene import Membership, Scene, SceneTracker
from cpt_predictor.scene.zone_file import conflicts_from_yaml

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

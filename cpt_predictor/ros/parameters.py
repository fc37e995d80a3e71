"""The node's parameters: one declaration table (name, default, range, description, settable at run time),
and what their values mean for the core (:func:`node_settings`).

Defaults come from the core's configuration classes (:class:`~cpt_predictor.online.predictor.PredictorConfig`,
:class:`~cpt_predictor.online.frame_assembler.AssemblerConfig`), so the node, ``predict`` and
``config/params.yaml`` (checked by ``test/test_node_parameters.py``) cannot drift apart.  Ranges go
into the descriptors, where rclpy enforces them on every set (at start and at run time).  The
values become the core's configurations in one place, :func:`node_settings` (the units, and the ego
only with its topic); no rclpy here, so that is tested without a node.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cpt_predictor.formats.autoware import LABEL_NAMES, VEHICLE_LABELS
from cpt_predictor.formats.modes import MAX_MODE_HORIZON_S, ModeOutput, forecast_paths
from cpt_predictor.formats.prediction_rows import RowOptions
from cpt_predictor.formats.track_messages import MAP_FRAME
from cpt_predictor.model.model_file import default_model_path
from cpt_predictor.online.frame_assembler import AssemblerConfig
from cpt_predictor.online.frame_skipping import MAX_FRAME_LAG_MS
from cpt_predictor.online.predictor import PredictorConfig
from cpt_predictor.scene.conflicts import ConflictZone
from cpt_predictor.scene.map_loading import MAP_PROJECTORS

#: Per-object topics; group 1 is the object id (``/tracked_objects/track_12/pose`` -> ``12``, the
#: naming of :func:`cpt_predictor.formats.track_messages.pose_topic`; ``/tracked_objects/car7/pose`` -> ``car7``).
DEFAULT_POSE_REGEX = r"^/tracked_objects/(?:track_)?([A-Za-z0-9_]+)/pose$"
#: The node's input styles (``autoware_predicted``: companion mode).
INPUT_STYLES = ("odometry", "pose", "autoware", "autoware_predicted")


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter."""

    name: str
    default: str | float | int | bool | tuple[str, ...]
    description: str
    #: Settable at run time (else read-only after start).
    dynamic: bool = False
    #: Inclusive (low, high) for numbers, enforced by rclpy.
    range: tuple[float, float] | None = None
    #: Allowed values of a string.
    choices: tuple[str, ...] = ()


_P, _A, _M = PredictorConfig(), AssemblerConfig(), ModeOutput()

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("map_file", "", "Lanelet2 map (.osm or .bin), required (the launch files' map_file argument); "
                  "conflict zones from its RightOfWay rules"),
    ParameterSpec("paths_file", "", "optional reference-path YAML instead of the map's rules"),
    ParameterSpec("model_file", "", "CPT parameter file (empty: the shipped one for the map's kind, "
                  "config/cpt_params.yaml at roundabouts, config/cpt_params_junction.yaml at junctions); settable at "
                  "run time: a file that does not load is rejected and the old model kept", dynamic=True),
    ParameterSpec("map_projector", "auto", "how map coordinates are made: 'auto' (a node's local_x / local_y tags "
                  "where every node carries them, as Autoware's maps and its tracker's frame; else 'utm'), 'local' "
                  "(local_x / local_y required) or 'utm' (UTM projection of lat/lon at map_origin_lat / "
                  "map_origin_lon; the INTERACTION maps: origin 0, 0)", choices=MAP_PROJECTORS),
    ParameterSpec("map_origin_lat", 0.0, "origin latitude of the UTM projection (map_projector utm, or auto on a map "
                  "without local_x / local_y)", range=(-90.0, 90.0)),
    ParameterSpec("map_origin_lon", 0.0, "origin longitude of the UTM projection", range=(-180.0, 180.0)),
    ParameterSpec("input_style", "odometry", "'odometry' (nav_msgs/Odometry on ~/input/odometry), 'pose' (one "
                  "topic per object), 'autoware' (autoware_perception_msgs/TrackedObjects on ~/input/objects) or "
                  "'autoware_predicted' (an upstream predictor's PredictedObjects on ~/input/predicted_objects, "
                  "republished with the conflict-point targets' paths replaced: companion mode)",
                  choices=INPUT_STYLES),
    ParameterSpec("autoware_classes", tuple(sorted(LABEL_NAMES[label] for label in VEHICLE_LABELS)),
                  "styles autoware and autoware_predicted: the classes (ObjectClassification labels) that are "
                  "predicted; the others are passed through"),
    ParameterSpec("use_ego_odometry", False, "subscribe ~/input/ego_odometry, the ego vehicle's nav_msgs/Odometry in "
                  "frame_id (Autoware: /localization/kinematic_state); the ego then pairs like any tracked object"),
    ParameterSpec("ego_id", "ego", "the ego vehicle's object id in the pairs"),
    ParameterSpec("ego_reliability", "reliable", "QoS reliability of the ego topic",
                  choices=("best_effort", "reliable")),
    ParameterSpec("predict_ego_decision", False, "predict the ego's own decision when it is the target (default: "
                  "no; the pair still reports p_Iy and the TTCs)"),
    ParameterSpec("publish_modes", True, "publish each pair's two predicted trajectories (modes) in the document, "
                  "the typed message, PredictedObjects and the markers"),
    ParameterSpec("mode_horizon_s", _M.horizon_s, "how far ahead the modes go (s; Autoware's predictor: 15 s); "
                  "past the model's 3 s the drivers carry on along the merging path extended by the map's lanes",
                  range=(0.1, MAX_MODE_HORIZON_S)),
    ParameterSpec("mode_step_s", _M.step_s, "the modes' step (s; Autoware's predictor: 0.5 s); mode_horizon_s "
                  "must be a whole number of steps", range=(0.05, MAX_MODE_HORIZON_S)),
    ParameterSpec("publish_explanations", True, "a short explanation per pair in the predictions document "
                  "(the two prospects, p_Iy, what decided)"),
    ParameterSpec("publish_predicted_objects", True, "publish autoware_perception_msgs/PredictedObjects on "
                  "~/output/objects: every tracked object of the frame (built only for a listener)"),
    ParameterSpec("publish_typed", True, "also publish cpt_predictor_msgs/PairPredictionArray on ~/output/pairs "
                  "(needs the interface package; without it the node warns once and publishes JSON only)"),
    ParameterSpec("pose_topic_regex", DEFAULT_POSE_REGEX,
                  "per-object topics (input_style pose); group 1 is the object id"),
    ParameterSpec("topic_discovery_period_s", 1.0, "how often to look for new per-object topics", range=(0.01, 60.0)),
    ParameterSpec("input_reliability", "best_effort", "input QoS reliability: best_effort (sensor data) or reliable",
                  choices=("best_effort", "reliable")),
    ParameterSpec("input_depth", 1000, "input QoS history depth (messages): keep several frames' worth (odometry: "
                  "objects x frames; a full queue drops the oldest, counted as input_lost)", range=(1, 100_000)),
    ParameterSpec("frame_id", MAP_FRAME, "frame of the input poses; other frames are rejected"),
    ParameterSpec("history_s", _P.window * _P.dt_ms / 1000.0, "trailing window of the model (s)",
                  range=(0.2, 10.0)),
    ParameterSpec("dt_s", _P.dt_ms / 1000.0, "sample period of the window (s)", range=(0.01, 1.0)),
    ParameterSpec("max_target_dist_m", _P.max_target_dist_m,
                  "targets are active at most this far before the conflict point", dynamic=True, range=(1.0, 500.0)),
    ParameterSpec("max_interacting_dist_m", _P.max_interacting_dist_m,
                  "interacting vehicles: at most this far before it", dynamic=True, range=(1.0, 500.0)),
    ParameterSpec("stale_timeout_s", _P.stale_ms / 1000.0, "objects not seen for this long are forgotten",
                  range=(0.1, 60.0)),
    ParameterSpec("frame_quiet_ms", _A.frame_quiet_ms, "process a frame when no message for it came for this long",
                  range=(1, 10_000)),
    ParameterSpec("max_frame_lag_ms", MAX_FRAME_LAG_MS, "when the node falls behind: of the frames one drain of the "
                  "input completes, those received more than this long ago (wall time) are skipped, counted as "
                  "frames_skipped; the newest is always predicted (online/frame_skipping.py)", range=(0, 3_600_000)),
    ParameterSpec("time_jump_ms", _A.time_jump_ms, "stamps this far from the frames' time line are off it (held "
                  "for their object; see the frame assembler)", range=(100, 3_600_000)),
    ParameterSpec("jump_confirm_ms", _A.jump_confirm_ms, "objects off the line this long (wall) without a message "
                  "on it may move the line (a loop or a seek)", range=(0, 60_000)),
    ParameterSpec("max_stamp_ahead_ms", _A.max_stamp_ahead_ms, "stamps this far ahead of the node's clock (sim or "
                  "wall) are rejected", range=(0, 3_600_000)),
    ParameterSpec("off_map_margin_m", 100.0, "positions farther than this outside the bounding box of the map's "
                  "reference paths are rejected (off the map)", range=(0.0, 100_000.0)),
    ParameterSpec("publish_markers", True, "publish ~/markers for RViz (built only while someone subscribes)",
                  dynamic=True),
    ParameterSpec("marker_lifetime_s", 0.5, "lifetime of the pair markers", dynamic=True, range=(0.0, 60.0)),
    ParameterSpec("diagnostics_period_s", 1.0, "period of /diagnostics", range=(0.01, 60.0)),
    ParameterSpec("processing_time_tolerance_ms", 100.0, "diagnostics WARN while a frame's processing time exceeds "
                  "this (is_processing_in_time false; Autoware's predictor's key)", range=(0.0, 60_000.0)),
    ParameterSpec("processing_time_consecutive_excess_tolerance_ms", 1000.0, "diagnostics ERROR once the "
                  "processing time has exceeded its tolerance for this long (stamps)", range=(0.0, 600_000.0)),
)

#: The table by name.
BY_NAME: dict[str, ParameterSpec] = {p.name: p for p in PARAMETERS}


def choice_problem(name: str, value: object) -> str | None:
    """Why ``value`` is not allowed for string parameter ``name`` (rclpy has no enum ranges), or None."""
    spec = BY_NAME.get(name)
    if spec is not None and spec.choices and value not in spec.choices:
        return f"{name} must be one of {', '.join(spec.choices)}, got {value!r}"
    if name == "autoware_classes":
        known = set(LABEL_NAMES.values())
        unknown = [c for c in value if c not in known]  # type: ignore[union-attr]
        if unknown:
            return f"autoware_classes: unknown classes {unknown} (known: {', '.join(sorted(known))})"
    return None


def markdown_table() -> str:
    """The README's parameter table, from :data:`PARAMETERS` (``test/test_node_parameters.py`` keeps them equal)."""
    lines = ["| parameter | default | range / choices | run time | meaning |", "| --- | --- | --- | --- | --- |"]
    for p in PARAMETERS:
        if isinstance(p.default, tuple):
            default = ", ".join(p.default)
        elif isinstance(p.default, bool):
            default = str(p.default).lower()
        elif p.default == "":
            default = '""'
        else:
            default = str(p.default)
        limits = (", ".join(p.choices) if p.choices else
                  f"{p.range[0]:g} .. {p.range[1]:g}" if p.range is not None else "")
        lines.append(f"| `{p.name}` | `{default}` | {limits} | {'settable' if p.dynamic else 'read-only'} | "
                     f"{p.description.replace('|', '/')} |")
    return "\n".join(lines) + "\n"


#: String parameters whose value must be one of their choices (checked at start; rclpy has no enum ranges).
_CHOICE_PARAMETERS = ("input_style", "input_reliability", "ego_reliability", "autoware_classes", "map_projector")


def resolve_existing(path: str) -> str:
    """``path`` as given if it exists, else relative to the package's source tree (for config files); "" stays ""."""
    if not path.strip():
        return ""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return str(p)
    here = Path(__file__).resolve().parents[2] / p
    return str(here) if here.exists() else str(p)


def model_path(value: str, kind: str = "roundabout") -> str:
    """The model file a ``model_file`` value names: when empty, the shipped one for a scene of ``kind``
    (:func:`~cpt_predictor.model.model_file.default_model_path`)."""
    return value or str(default_model_path(kind))


@dataclass(frozen=True)
class NodeSettings:
    """What the node's parameter values mean for the core, worked out once."""

    #: ``odometry``, ``pose`` or ``autoware``.
    input_style: str
    #: The Lanelet2 map and the optional reference-path YAML, resolved (:func:`resolve_existing`; "" if not given).
    map_file: str
    paths_file: str
    #: The model file as the node reports it (:func:`model_path`).
    model_path: str
    #: The ego vehicle's object id, "" without an ego (``use_ego_odometry`` false).
    ego_id: str
    predictor: PredictorConfig
    #: The assembler's thresholds; its ``map_box`` is the scene's (:meth:`assembler_config`).
    assembler: AssemblerConfig
    #: Margin (m) of the map box around the scene's reference paths.
    off_map_margin_m: float
    predict_ego_decision: bool
    publish_modes: bool
    #: The modes' horizon and step.
    mode_output: ModeOutput = ModeOutput()
    #: How the map's coordinates are made (:func:`~cpt_predictor.scene.map_loading.load_map_with_coordinates`).
    map_projector: str = "auto"
    map_origin: tuple[float, float] = (0.0, 0.0)
    publish_explanations: bool = True

    def assembler_config(self, map_box: tuple[float, float, float, float] | None) -> AssemblerConfig:
        """The assembler's configuration with the scene's map box."""
        return dataclasses.replace(self.assembler, map_box=map_box)

    def row_options(self, zones: Sequence[ConflictZone], lanelet_map: Any = None) -> RowOptions:
        """The rows the node publishes: its ego's view, and, if published, the modes on each zone's merging
        path extended along ``lanelet_map``'s lanes (:func:`~cpt_predictor.formats.modes.forecast_paths`)."""
        return RowOptions(ego_id=self.ego_id, predict_ego_decision=self.predict_ego_decision,
                          mode_paths=forecast_paths(zones, lanelet_map) if self.publish_modes else None,
                          mode_output=self.mode_output, explanations=self.publish_explanations)


def node_settings(values: Mapping[str, Any]) -> NodeSettings:
    """The settings of the parameter ``values`` (name -> value, every parameter of :data:`PARAMETERS`).

    ValueError names a string outside its choices, an empty ``map_file`` (without ``paths_file``) and a mode
    horizon that is not a whole number of mode steps.
    """
    for name in _CHOICE_PARAMETERS:
        problem = choice_problem(name, values[name])
        if problem:
            raise ValueError(problem)
    map_file, paths_file = (resolve_existing(values[k]) if values[k].strip() else ""
                            for k in ("map_file", "paths_file"))
    if not map_file and not paths_file:
        raise ValueError("parameter map_file is empty: give the Lanelet2 map (ros2 launch cpt_predictor "
                         "cpt_predictor.launch.xml map_file:=MAP.osm, or --ros-args -p map_file:=MAP.osm)")
    style = values["input_style"]
    ego_id = values["ego_id"] if values["use_ego_odometry"] else ""
    predictor = PredictorConfig(
        window=int(round(values["history_s"] / values["dt_s"])),
        dt_ms=int(round(values["dt_s"] * 1000)),
        max_target_dist_m=values["max_target_dist_m"],
        max_interacting_dist_m=values["max_interacting_dist_m"],
        stale_ms=int(values["stale_timeout_s"] * 1000),
    )
    assembler = AssemblerConfig(frame_id=values["frame_id"], single_stream=style != "pose",
                                frame_quiet_ms=int(values["frame_quiet_ms"]), ego_id=ego_id,
                                time_jump_ms=int(values["time_jump_ms"]),
                                jump_confirm_ms=int(values["jump_confirm_ms"]),
                                max_stamp_ahead_ms=int(values["max_stamp_ahead_ms"]))
    return NodeSettings(input_style=style, map_file=map_file, paths_file=paths_file,
                        model_path=model_path(values["model_file"]), ego_id=ego_id, predictor=predictor,
                        assembler=assembler, off_map_margin_m=float(values["off_map_margin_m"]),
                        predict_ego_decision=bool(values["predict_ego_decision"]),
                        publish_modes=bool(values["publish_modes"]), map_projector=values["map_projector"],
                        map_origin=(float(values["map_origin_lat"]), float(values["map_origin_lon"])),
                        publish_explanations=bool(values["publish_explanations"]), mode_output=_mode_output(values))


def _mode_output(values: Mapping[str, Any]) -> ModeOutput:
    """The modes' horizon and step of the parameter values; ValueError names the two parameters."""
    try:
        return ModeOutput(float(values["mode_horizon_s"]), float(values["mode_step_s"]))
    except ValueError as exc:
        raise ValueError(f"parameters mode_horizon_s / mode_step_s: {exc}") from None


#: The node's name in the parameter file and the schema.
NODE_NAME = "cpt_predictor"


def _json_value(default: object) -> object:
    return list(default) if isinstance(default, tuple) else default


def json_schema() -> dict[str, object]:
    """``schema/cpt_predictor.schema.json`` (draft-07, Autoware's layout) from :data:`PARAMETERS`.

    Every parameter has its type, description and default; numbers their range (``minimum`` /
    ``maximum``), strings with choices an ``enum``.  The shipped file is this, written with
    ``json.dumps(json_schema(), indent=2)`` (``test/test_parameter_schema.py`` keeps them equal).
    """
    properties: dict[str, dict[str, object]] = {}
    for p in PARAMETERS:
        d = p.default
        if isinstance(d, bool):
            prop: dict[str, object] = {"type": "boolean"}
        elif isinstance(d, int):
            prop = {"type": "integer"}
        elif isinstance(d, float):
            prop = {"type": "number"}
        elif isinstance(d, tuple):
            prop = {"type": "array", "items": {"type": "string"}}
            if p.name == "autoware_classes":
                prop["items"] = {"type": "string", "enum": sorted(LABEL_NAMES.values())}
        else:
            prop = {"type": "string"}
        prop["description"] = p.description
        prop["default"] = _json_value(d)
        if p.range is not None:
            low, high = p.range
            prop["minimum"], prop["maximum"] = (int(low), int(high)) if prop["type"] == "integer" else (low, high)
        if p.choices:
            prop["enum"] = list(p.choices)
        properties[p.name] = prop
    return {
        "$schema": "http://json-schema.org/draft-07/schema#",
        "title": f"Parameters for {NODE_NAME}_node",
        "type": "object",
        "definitions": {
            NODE_NAME: {
                "type": "object",
                "properties": properties,
                "required": [p.name for p in PARAMETERS],
                "additionalProperties": False,
            }
        },
        "properties": {
            "/**": {
                "type": "object",
                "properties": {"ros__parameters": {"$ref": f"#/definitions/{NODE_NAME}"}},
                "required": ["ros__parameters"],
                "additionalProperties": False,
            }
        },
        "required": ["/**"],
        "additionalProperties": False,
    }


def _yaml_value(value: object) -> str:
    import json

    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "[" + ", ".join(value) + "]"
    if isinstance(value, str):
        return json.dumps(value)  # a YAML double-quoted scalar (the regex's backslashes escaped)
    return repr(value)


def parameter_file() -> str:
    """``config/cpt_predictor.param.yaml``: every parameter at its default, under ``/**:`` / ``ros__parameters``.

    Autoware's convention (any node name matches ``/**``); the map is the launch files' ``map_file``
    argument, so ``map_file`` is empty here (``test/test_parameter_schema.py`` keeps the file equal to this).
    """
    lines = [
        "# Parameters of cpt_predictor_node, every one at its default (schema/cpt_predictor.schema.json;",
        "# generated from cpt_predictor/ros/parameters.py: python -c 'from cpt_predictor.ros.parameters import",
        "# parameter_file; print(parameter_file(), end=\"\")' > config/cpt_predictor.param.yaml).",
        "# map_file is the launch files' argument:",
        "#   ros2 launch cpt_predictor cpt_predictor.launch.xml map_file:=MAP.osm",
        "/**:",
        "  ros__parameters:",
    ]
    lines += [f"    {p.name}: {_yaml_value(p.default)}" for p in PARAMETERS]
    return "\n".join(lines) + "\n"

"""The node's topics: private names (Autoware's convention) and the absolute names they default to.

``cpt_predictor_node`` subscribes and publishes on private names only (``~/input/...``,
``~/output/...``, ``~/debug/...``), which a stack remaps; ``launch/cpt_predictor.launch.xml`` (and its
``.launch.py`` twin) remap each to the argument of the same name, whose default is the name in
:data:`DEFAULT_TOPICS`: the absolute names the node used before (and Autoware's names for its own
topics).  ``test/test_launch.py`` keeps the launch files' defaults equal to this table; every tool
that starts the node itself (the demo, the tests, the benchmarks) passes :func:`remap_arguments`.

Unremapped, a private name resolves under the node's name: ``~/output/predictions`` of the node
``cpt_predictor`` is ``/cpt_predictor/output/predictions`` (still ending in ``/predictions``).
No ROS import.
"""

from __future__ import annotations

from cpt_predictor.formats.autoware import TRACKED_OBJECTS_TOPIC
from cpt_predictor.formats.track_messages import ODOMETRY_TOPIC, PREDICTIONS_TOPIC

#: The ego vehicle's odometry in Autoware.
EGO_ODOMETRY_TOPIC = "/localization/kinematic_state"
#: An upstream predictor's PredictedObjects (companion mode): where a stack would move
#: ``map_based_prediction``'s output when this node publishes the stack's ``objects`` instead.
UPSTREAM_PREDICTED_OBJECTS_TOPIC = "/perception/object_recognition/prediction/map_based/objects"

#: Private name -> (default absolute name, message type, what it carries).
TOPICS: dict[str, tuple[str, str, str]] = {
    "~/input/objects": (TRACKED_OBJECTS_TOPIC, "autoware_perception_msgs/msg/TrackedObjects",
                        "tracked objects, input_style autoware"),
    "~/input/odometry": (ODOMETRY_TOPIC, "nav_msgs/msg/Odometry",
                         "tracked objects, one topic for all (child_frame_id = object id), input_style odometry"),
    "~/input/predicted_objects": (UPSTREAM_PREDICTED_OBJECTS_TOPIC, "autoware_perception_msgs/msg/PredictedObjects",
                                  "an upstream predictor's objects, input_style autoware_predicted (companion)"),
    "~/input/ego_odometry": (EGO_ODOMETRY_TOPIC, "nav_msgs/msg/Odometry",
                             "the ego vehicle, with use_ego_odometry"),
    "~/output/objects": ("/cpt_predictor/predicted_objects", "autoware_perception_msgs/msg/PredictedObjects",
                         "every object of the frame with its predicted paths"),
    "~/output/pairs": ("/cpt_predictor/pair_predictions", "cpt_predictor_msgs/msg/PairPredictionArray",
                       "the pairs, typed"),
    "~/output/predictions": (PREDICTIONS_TOPIC, "std_msgs/msg/String", "the predictions document (JSON)"),
    "~/debug/markers": ("/cpt_predictor/markers", "visualization_msgs/msg/MarkerArray", "RViz markers"),
    "~/debug/processing_time_ms": ("/cpt_predictor/debug/processing_time_ms", "std_msgs/msg/Float64",
                                   "each frame's processing time (ms)"),
}
#: Private name -> default absolute name.
DEFAULT_TOPICS: dict[str, str] = {name: t[0] for name, t in TOPICS.items()}


def remap_arguments(overrides: dict[str, str] | None = None) -> list[str]:
    """``-r ~/name:=/default ...`` for every private topic (``overrides``: private name -> other name).

    The ROS arguments that give a node started by hand the launch files' default names; put them
    after ``--ros-args``.
    """
    topics = dict(DEFAULT_TOPICS, **(overrides or {}))
    unknown = set(topics) - set(DEFAULT_TOPICS)
    if unknown:
        raise KeyError(f"not topics of the node: {sorted(unknown)} (known: {sorted(DEFAULT_TOPICS)})")
    out: list[str] = []
    for name, target in topics.items():
        out += ["-r", f"{name}:={target}"]
    return out

"""cpt_predictor_node, Autoware style: the Python twin of ``cpt_predictor.launch.xml`` (same arguments).

    ros2 launch cpt_predictor cpt_predictor.launch.py map_file:=/path/to/lanelet2_map.osm

``test/test_launch.py`` starts both files with the launch library and checks that they describe
the same node (parameters and remaps).
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

#: Private topic -> (argument's default, description); the XML file's table, in its order.
TOPICS = (
    ("input/objects", "/perception/object_recognition/tracking/objects",
     "autoware_perception_msgs/TrackedObjects (input_style autoware)"),
    ("input/odometry", "/tracked_objects/odometry",
     "nav_msgs/Odometry, one topic for every object (input_style odometry)"),
    ("input/predicted_objects", "/perception/object_recognition/prediction/map_based/objects",
     "autoware_perception_msgs/PredictedObjects of an upstream predictor (input_style autoware_predicted)"),
    ("input/ego_odometry", "/localization/kinematic_state",
     "the ego vehicle's nav_msgs/Odometry (with use_ego_odometry)"),
    ("output/objects", "/cpt_predictor/predicted_objects", "autoware_perception_msgs/PredictedObjects"),
    ("output/pairs", "/cpt_predictor/pair_predictions", "cpt_predictor_msgs/PairPredictionArray"),
    ("output/predictions", "/cpt_predictor/predictions", "std_msgs/String: the predictions document (JSON)"),
    ("debug/markers", "/cpt_predictor/markers", "visualization_msgs/MarkerArray"),
    ("debug/processing_time_ms", "/cpt_predictor/debug/processing_time_ms", "std_msgs/Float64 per frame"),
)


def generate_launch_description() -> LaunchDescription:
    """The arguments and the node (see the module docstring)."""
    args = [
        DeclareLaunchArgument("map_file", description="Lanelet2 map (.osm, or .bin): the conflict zones come from "
                              "its RightOfWay rules (required)"),
        DeclareLaunchArgument("param_path", default_value=PathJoinSubstitution(
            [FindPackageShare("cpt_predictor"), "config", "cpt_predictor.param.yaml"]),
            description="the node's parameter file (schema/cpt_predictor.schema.json)"),
        DeclareLaunchArgument("model_file", default_value="",
                              description="CPT parameter file (empty: the shipped one for the map's kind, "
                                          "config/cpt_params.yaml at roundabouts, config/cpt_params_junction.yaml "
                                          "at junctions)"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="take the node's clock from /clock (bag replay)"),
        DeclareLaunchArgument("node_name", default_value="cpt_predictor"),
    ]
    args += [DeclareLaunchArgument(name, default_value=default, description=text) for name, default, text in TOPICS]
    node = Node(
        package="cpt_predictor",
        executable="cpt_predictor_node",
        name=LaunchConfiguration("node_name"),
        output="screen",
        parameters=[
            LaunchConfiguration("param_path"),
            {"map_file": LaunchConfiguration("map_file"), "model_file": LaunchConfiguration("model_file"),
             "use_sim_time": LaunchConfiguration("use_sim_time")},
        ],
        remappings=[(f"~/{name}", LaunchConfiguration(name)) for name, _, _ in TOPICS],
    )
    return LaunchDescription([*args, node])

<?xml version="1.0"?>
<!--
  cpt_predictor_node, Autoware style: parameters from param_path, the map as an argument, the
  node's private topics remapped to the stack's names (defaults: the names the node used before
  private names, and Autoware's).  Run (ROS 2):
    ros2 launch cpt_predictor cpt_predictor.launch.xml map_file:=/path/to/lanelet2_map.osm
  The twin cpt_predictor.launch.py takes the same arguments; test/test_launch.py starts both with
  the launch library and checks that they describe the same node.
-->
<launch>
  <arg name="map_file" description="Lanelet2 map (.osm, or .bin): the conflict zones come from its RightOfWay rules (required)"/>
  <arg name="param_path" default="$(find-pkg-share cpt_predictor)/config/cpt_predictor.param.yaml" description="the node's parameter file (schema/cpt_predictor.schema.json)"/>
  <arg name="model_file" default="" description="CPT parameter file (empty: the shipped one for the map's kind, config/cpt_params.yaml at roundabouts, config/cpt_params_junction.yaml at junctions)"/>
  <arg name="use_sim_time" default="false" description="take the node's clock from /clock (bag replay)"/>
  <arg name="node_name" default="cpt_predictor"/>
  <!-- inputs -->
  <arg name="input/objects" default="/perception/object_recognition/tracking/objects" description="autoware_perception_msgs/TrackedObjects (input_style autoware)"/>
  <arg name="input/odometry" default="/tracked_objects/odometry" description="nav_msgs/Odometry, one topic for every object (input_style odometry)"/>
  <arg name="input/predicted_objects" default="/perception/object_recognition/prediction/map_based/objects" description="autoware_perception_msgs/PredictedObjects of an upstream predictor (input_style autoware_predicted)"/>
  <arg name="input/ego_odometry" default="/localization/kinematic_state" description="the ego vehicle's nav_msgs/Odometry (with use_ego_odometry)"/>
  <!-- outputs -->
  <arg name="output/objects" default="/cpt_predictor/predicted_objects" description="autoware_perception_msgs/PredictedObjects"/>
  <arg name="output/pairs" default="/cpt_predictor/pair_predictions" description="cpt_predictor_msgs/PairPredictionArray"/>
  <arg name="output/predictions" default="/cpt_predictor/predictions" description="std_msgs/String: the predictions document (JSON)"/>
  <arg name="debug/markers" default="/cpt_predictor/markers" description="visualization_msgs/MarkerArray"/>
  <arg name="debug/processing_time_ms" default="/cpt_predictor/debug/processing_time_ms" description="std_msgs/Float64 per frame"/>

  <node pkg="cpt_predictor" exec="cpt_predictor_node" name="$(var node_name)" output="screen">
    <param from="$(var param_path)"/>
    <param name="map_file" value="$(var map_file)"/>
    <param name="model_file" value="$(var model_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
    <remap from="~/input/objects" to="$(var input/objects)"/>
    <remap from="~/input/odometry" to="$(var input/odometry)"/>
    <remap from="~/input/predicted_objects" to="$(var input/predicted_objects)"/>
    <remap from="~/input/ego_odometry" to="$(var input/ego_odometry)"/>
    <remap from="~/output/objects" to="$(var output/objects)"/>
    <remap from="~/output/pairs" to="$(var output/pairs)"/>
    <remap from="~/output/predictions" to="$(var output/predictions)"/>
    <remap from="~/debug/markers" to="$(var debug/markers)"/>
    <remap from="~/debug/processing_time_ms" to="$(var debug/processing_time_ms)"/>
  </node>
</launch>

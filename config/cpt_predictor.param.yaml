# Parameters of cpt_predictor_node, every one at its default (schema/cpt_predictor.schema.json;
# generated from cpt_predictor/ros/parameters.py: python -c 'from cpt_predictor.ros.parameters import
# parameter_file; print(parameter_file(), end="")' > config/cpt_predictor.param.yaml).
# map_file is the launch files' argument:
#   ros2 launch cpt_predictor cpt_predictor.launch.xml map_file:=MAP.osm
/**:
  ros__parameters:
    map_file: ""
    paths_file: ""
    model_file: ""
    map_projector: "auto"
    map_origin_lat: 0.0
    map_origin_lon: 0.0
    input_style: "odometry"
    autoware_classes: [BUS, CAR, MOTORCYCLE, TRAILER, TRUCK]
    use_ego_odometry: false
    ego_id: "ego"
    ego_reliability: "reliable"
    predict_ego_decision: false
    publish_modes: true
    mode_horizon_s: 15.0
    mode_step_s: 0.5
    publish_explanations: true
    publish_predicted_objects: true
    publish_typed: true
    pose_topic_regex: "^/tracked_objects/(?:track_)?([A-Za-z0-9_]+)/pose$"
    topic_discovery_period_s: 1.0
    input_reliability: "best_effort"
    input_depth: 1000
    frame_id: "map"
    history_s: 1.0
    dt_s: 0.1
    max_target_dist_m: 40.0
    max_interacting_dist_m: 60.0
    stale_timeout_s: 1.0
    frame_quiet_ms: 10
    max_frame_lag_ms: 300
    time_jump_ms: 1000
    jump_confirm_ms: 300
    max_stamp_ahead_ms: 1000
    off_map_margin_m: 100.0
    publish_markers: true
    marker_lifetime_s: 0.5
    diagnostics_period_s: 1.0
    processing_time_tolerance_ms: 100.0
    processing_time_consecutive_excess_tolerance_ms: 1000.0

# Parameters of cpt_predictor_node for the INTERACTION DR_USA_Roundabout_FT map.
#   cpt_predictor_node --ros-args --params-file config/params.yaml [-p map_file:=OTHER.osm]
# A relative path is looked up in the working directory, then relative to the package source tree
# (so this default works from a checkout next to ../shared/data).
cpt_predictor:
  ros__parameters:
    map_file: ../shared/data/interaction/maps/DR_USA_Roundabout_FT.osm
    model_file: ""                       # empty: the shipped config/cpt_params.yaml
    input_style: odometry                # or: pose (one topic per object), autoware (TrackedObjects)
    odometry_topic: /tracked_objects/odometry
    tracked_objects_topic: /perception/object_recognition/tracking/objects   # style autoware
    autoware_classes: [BUS, CAR, MOTORCYCLE, TRAILER, TRUCK]                  # style autoware: predicted classes
    ego_odometry_topic: ""               # the AV's odometry (Autoware: /localization/kinematic_state); "" = no ego
    ego_id: ego
    ego_reliability: reliable
    predict_ego_decision: false          # the ego as target: report p_Iy and TTCs, not its own decision
    publish_modes: true                  # the two predicted trajectories per pair (document, typed, markers)
    predicted_objects_topic: ~/predicted_objects   # autoware_perception_msgs/PredictedObjects; "" = off
    publish_typed: true                  # cpt_predictor_msgs/PairPredictionArray on ~/pair_predictions
    pose_topic_regex: ^/tracked_objects/(?:track_)?([A-Za-z0-9_]+)/pose$   # group 1: the object id
    topic_discovery_period_s: 1.0        # how often to look for new per-object topics (style pose)
    input_reliability: best_effort       # sensor-data QoS; 'reliable' to match a reliable recorder
    input_depth: 1000
    frame_id: map
    history_s: 1.0
    dt_s: 0.1
    max_target_dist_m: 40.0              # = PredictorConfig's default (the merging paths' 40 m)
    max_interacting_dist_m: 60.0         # = PredictorConfig's default (the circulating paths' 60 m)
    stale_timeout_s: 1.0
    frame_quiet_ms: 10
    max_frame_lag_ms: 300
    time_jump_ms: 1000                   # stamps this far from the frames' time line are held (frame assembler)
    jump_confirm_ms: 300                 # a loop or a seek of all objects moves the line after this long
    max_stamp_ahead_ms: 1000             # stamps this far ahead of the node's clock (sim or wall) are rejected
    off_map_margin_m: 100.0
    publish_markers: true                # built only while someone (RViz) subscribes
    marker_lifetime_s: 0.5
    diagnostics_period_s: 1.0
    use_sim_time: false

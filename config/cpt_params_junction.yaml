schema: cpt_predictor/params
version: 2
model: interactive
cpt:
  alpha: 0.05
  beta: 0.9754086593819836
  lambda: 1.0
  gamma: 0.46639972120231504
  delta: 1.0
  u0: -0.04809748755685225
  temperature: 24.486265549208653
  weighting: rank_dependent
  asc_yield: 129.08372660590737
utility:
  features:
  - speed
  - acceleration
  - jerk
  - proximity
  theta:
  - 2.761353711059099
  - 2.40656050435277
  - 2.519791812205576
  - 0.0
  scales:
  - 5.0
  - 2.0
  - 2.0
  - 10.0
  v_traffic: 8.0
  horizon: 30
  dt: 0.1
  decel_max: 6.0
  reaction_time_s: 0.75
  lookahead_s: 10.0
interaction:
  wait_weight: -18.053356995762794
  occupancy_weight: -63.18510083397097
  headway_s: 9.264679176402602
  wait_headway_s: 8.531408930887482
  belief:
    intercept: 2.8368270878975745
    gap: 0.0265819119257796
    d_target: -3.8976326026717065
    v_target: 2.2983041621673634
    d_interacting: 2.2980919451395687
    v_interacting: -3.9201362367874415
provenance:
  data: '20 track files of DR_USA_Intersection_GL (555871 rows; map DR_USA_Intersection_GL.osm);
    1457 interaction cases, 52332 frames; theta by IOC on 244 decision-free merging
    segments; reaction time by grid search on the logistic loss; fitted: wait_weight,
    occupancy_weight, headway_s, wait_headway_s, belief_intercept, belief_gap, belief_d_target,
    belief_v_target, belief_d_interacting, belief_v_interacting, asc_yield, temperature,
    alpha, beta, gamma, delta, u0'
  date: '2026-12-19'
  command: cpt-predictor train --map interaction/maps/DR_USA_Intersection_GL.osm --tracks
    interaction/recorded_trackfiles/DR_USA_Intersection_GL/vehicle_tracks_{000..019}.csv
    --out config/cpt_params_junction.yaml --workers 2 --no-progress
  metrics:
    cases: 1457.0
    frames: 52332.0
    frames_pass_fraction: 0.338607353053581
    segments_used: 244.0
    train_success_rate: 0.8730986776733165
    train_log_loss: 0.2690433312662787
    train_seconds: 507.5718406069991

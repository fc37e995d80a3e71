schema: cpt_predictor/params
version: 2
model: interactive
cpt:
  alpha: 0.05
  beta: 0.9841752493645044
  lambda: 1.0
  gamma: 0.7780031198563199
  delta: 0.8487679906690255
  u0: -0.03229143047823785
  temperature: 18.71151335407937
  weighting: rank_dependent
  asc_yield: 140.5897872490408
utility:
  features:
  - speed
  - acceleration
  - jerk
  - proximity
  theta:
  - 1.8271249177747895
  - 3.4790610553123957
  - 0.03824040463147333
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
  reaction_time_s: 1.5
  lookahead_s: 10.0
interaction:
  wait_weight: -20.349862702770434
  occupancy_weight: -60.37896832271687
  headway_s: 10.0
  wait_headway_s: 6.775652858949111
  belief:
    intercept: -1.2886564792430248
    gap: 0.07282796352477966
    d_target: -3.5399413899938947
    v_target: 0.4204585379832847
    d_interacting: 2.0086760314054435
    v_interacting: -1.8387561089304882
provenance:
  data: '30 track files of DR_USA_Roundabout_FT (812477 rows; map DR_USA_Roundabout_FT.osm);
    2326 interaction cases, 63699 frames; theta by IOC on 253 decision-free merging
    segments; reaction time by grid search on the logistic loss; fitted: wait_weight,
    occupancy_weight, headway_s, wait_headway_s, belief_intercept, belief_gap, belief_d_target,
    belief_v_target, belief_d_interacting, belief_v_interacting, asc_yield, temperature,
    alpha, beta, gamma, delta, u0'
  date: '2026-12-18'
  command: cpt-predictor train --map interaction/maps/DR_USA_Roundabout_FT.osm --tracks
    interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_{000..029}.csv
    --base config/cpt_params_paper.yaml --out config/cpt_params.yaml --no-progress
  metrics:
    cases: 2326.0
    frames: 63699.0
    frames_pass_fraction: 0.26052214320475986
    segments_used: 253.0
    train_success_rate: 0.9570008948335139
    train_log_loss: 0.10240290893094285
    train_seconds: 107.37599159599995

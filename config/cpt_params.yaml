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
modes:
  pass:
    desired_speed: 7.4116861531868325
    max_accel: 1.328975072391214
    relax_time_s: 1.8174534043332435
  yield:
    desired_speed: 5.571832013293542
    max_accel: 1.2808004686023096
    relax_time_s: 1.0626826876428617
    comfort_decel: 1.5
    time_headway_s: 5.355136587531509
    jam_gap_m: 25.35057748647404
  obstacle_s: 24.90605145802863
  release_headway_s: -1.739419626229573
  max_decel: 8.0
  provenance:
    data: 30 track files (vehicle_tracks_000.csv .. vehicle_tracks_029.csv) on DR_USA_Roundabout_FT.osm;
      63699 frames, 16595 of them passing
    date: '2026-12-19'
    command: cpt-predictor fit-modes --map interaction/maps/DR_USA_Roundabout_FT.osm
      --tracks interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_{000..029}.csv
      --model config/cpt_params.yaml --out config/cpt_params.yaml --workers 2 --no-progress
    metrics:
      frames: 63699.0
      fit_horizon_s: 3.0
      cv_pass_mode_ade_3s: 0.5445399470502138
      cv_pass_mode_fde_3s: 1.5936100719393413
      cv_pass_const_accel_ade_3s: 0.6889894146293069
      cv_pass_const_accel_fde_3s: 2.2169855689103914
      cv_yield_mode_ade_3s: 0.5125067834298266
      cv_yield_mode_fde_3s: 1.5198851737265577
      cv_yield_const_accel_ade_3s: 0.6852755376612499
      cv_yield_const_accel_fde_3s: 2.2888883691118003
      cv_folds: 5.0
      frames_pass: 9416.0
      loss_pass: 1.3258050135935742
      frames_yield: 45583.0
      loss_yield: 1.2711528862248718
      fit_seconds: 186.45406962300012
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

schema: cpt_predictor/params
version: 3
model: interactive
cpt:
  alpha: 0.05
  beta: 0.9819198769578549
  lambda: 1.0
  gamma: 0.8570985395550932
  delta: 0.7676627497197148
  u0: -0.08819748275152267
  temperature: 17.56626683699928
  weighting: rank_dependent
  asc_yield: 135.87886235471552
  lapse: 0.0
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
  wait_weight: -20.383071659121423
  occupancy_weight: -58.35082779300177
  headway_s: 10.0
  wait_headway_s: 6.129094768681341
  belief:
    intercept: -1.8909279275809665
    gap: 0.13155591407442305
    d_target: -4.4246886557608045
    v_target: -0.8550407416469252
    d_interacting: 1.975282207001994
    v_interacting: -1.743080450280058
    a_interacting: -0.5865173645376743
  target_zone: line
  noise_stakes: 0.0
  inertia: 19.98759932038875
route:
  intercept: -2.1285726880127203
  gap: 0.5312776073584814
  speed: 0.4137650766242042
  near: 1.6462585778691892
  outward: 1.106203089791649
  heading: 1.2455004483994405
  between: -0.03644201883071279
  diverged: -0.598319165646035
  passed: -5.713630047388963
  fold: belief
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
    date: '2026-12-20'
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
      fit_seconds: 406.1336826839997
provenance:
  data: '30 track files of DR_USA_Roundabout_FT (812477 rows; map DR_USA_Roundabout_FT.osm);
    2326 interaction cases, 63699 frames; theta by IOC on 253 decision-free merging
    segments; reaction time by grid search on the logistic loss; fitted: wait_weight,
    occupancy_weight, headway_s, wait_headway_s, belief_intercept, belief_gap, belief_d_target,
    belief_v_target, belief_d_interacting, belief_v_interacting, asc_yield, temperature,
    alpha, beta, gamma, delta, u0, belief_a_interacting, inertia; route model on 441055
    samples of vehicles on the circulating paths'
  date: '2026-12-20'
  command: cpt-predictor train --map interaction/maps/DR_USA_Roundabout_FT.osm --tracks
    interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_{000..029}.csv
    --base config/cpt_params_paper.yaml --out config/cpt_params.yaml --no-progress
    --workers 2
  metrics:
    cases: 2326.0
    frames: 63699.0
    frames_pass_fraction: 0.26052214320475986
    segments_used: 253.0
    train_success_rate: 0.9627937644233033
    train_log_loss: 0.09215396612834333
    route_samples: 441055.0
    train_seconds: 1019.1204188860011

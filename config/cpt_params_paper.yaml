schema: cpt_predictor/params
version: 2
model: paper
cpt:
  alpha: 0.5014999841740979
  beta: 1.0
  lambda: 1.0
  gamma: 0.28
  delta: 1.0
  u0: 0.0
  temperature: 1.0
  weighting: rank_dependent
  asc_yield: 0.0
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
  reaction_time_s: 1.0
  lookahead_s: 10.0
provenance:
  data: '30 track files of DR_USA_Roundabout_FT (812477 rows; map DR_USA_Roundabout_FT.osm);
    2327 interaction cases, 63702 frames; theta by IOC on 253 decision-free merging
    segments; proximity weight by grid search on the logistic loss; fitted: alpha,
    gamma'
  date: '2026-12-12'
  command: cpt-predictor train --map interaction/maps/DR_USA_Roundabout_FT.osm --tracks
    interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_{000..029}.csv
    --out ft_trained.yaml --plots ft_plots --no-progress
  metrics:
    cases: 2327.0
    frames: 63702.0
    frames_pass_fraction: 0.2605412702897868
    segments_used: 253.0
    train_success_rate: 0.4627013280587737
    train_log_loss: 0.6011925550964599
    train_seconds: 145.41213498700017

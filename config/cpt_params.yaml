schema: cpt_predictor/params
version: 2
model: interactive
cpt:
  alpha: 0.053768036352083076
  beta: 0.9774016393484393
  lambda: 1.0
  gamma: 0.9355762639674088
  delta: 0.7660158881768836
  u0: -0.589833086532158
  temperature: 18.631677762821287
  weighting: rank_dependent
  asc_yield: 138.3721955346691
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
  wait_weight: -20.61045306975241
  occupancy_weight: -64.40117915320347
  headway_s: 7.430019468206555
  wait_headway_s: 6.854651109312762
  belief:
    intercept: 2.7142141909518362
    gap: 0.0033763071286097004
    d_target: -5.145343931968044
    v_target: 1.92498836792312
    d_interacting: 2.595708500804911
    v_interacting: -3.408076267005881
provenance:
  data: '30 track files of DR_USA_Roundabout_FT (812477 rows; map DR_USA_Roundabout_FT.osm);
    2326 interaction cases, 63699 frames; theta by IOC on 253 decision-free merging
    segments; reaction time by grid search on the logistic loss; fitted: wait_weight,
    occupancy_weight, headway_s, wait_headway_s, belief_intercept, belief_gap, belief_d_target,
    belief_v_target, belief_d_interacting, belief_v_interacting, asc_yield, temperature,
    alpha, beta, gamma, delta, u0'
  date: '2026-12-18'
  command: cpt-predictor train --map ../shared/data/interaction/maps/DR_USA_Roundabout_FT.osm
    --tracks ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_000.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_001.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_002.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_003.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_004.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_005.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_006.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_007.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_008.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_009.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_010.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_011.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_012.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_013.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_014.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_015.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_016.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_017.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_018.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_019.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_020.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_021.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_022.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_023.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_024.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_025.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_026.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_027.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_028.csv
    ../shared/data/interaction/recorded_trackfiles/DR_USA_Roundabout_FT/vehicle_tracks_029.csv
    --base config/cpt_params_paper.yaml --out /tmp/cpt/train/ft_interactive.yaml --no-progress
  metrics:
    cases: 2326.0
    frames: 63699.0
    frames_pass_fraction: 0.26052214320475986
    segments_used: 253.0
    train_success_rate: 0.958727766526947
    train_log_loss: 0.09880311613611695
    train_seconds: 118.55589055499968

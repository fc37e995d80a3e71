schema: cpt_predictor/params
version: 4
model: interactive
cpt:
  alpha: 0.3177690336476497
  beta: 0.9941344493443005
  lambda: 1.0
  gamma: 0.44882141620750854
  delta: 0.6879909893578712
  u0: -0.8087835644104876
  temperature: 39.68901311532951
  weighting: rank_dependent
  asc_yield: 238.15361730650312
  lapse: 0.02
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
  reaction_time_s: 1.0
  lookahead_s: 10.0
interaction:
  wait_weight: -35.72767414639267
  occupancy_weight: -187.46878647215203
  headway_s: 7.8224457014263695
  wait_headway_s: 6.8785934210703825
  belief:
    intercept: 1.1981602034609153
    gap: -0.11767950298318189
    d_target: -4.968701679572504
    v_target: 6.171175880042928
    d_interacting: 2.7068018042327764
    v_interacting: -4.291427480746124
    a_interacting: -1.44792109519108
  target_zone: line
  noise_stakes: 0.0
  inertia: 36.54203504158096
  yield_ttc: 2.9796225157992464
  yield_ttc_cap_s: 10.0
route:
  intercept: -2.5386163061699634
  gap: 0.6322638155506691
  speed: -0.4888781591754315
  near: 1.9716067040286853
  outward: 1.032308838484522
  heading: 0.023025383455918685
  between: -0.06360655513681243
  diverged: -1.931838449115972
  passed: 1.3633785372785665
  fold: belief
provenance:
  data: '20 track files of DR_USA_Intersection_GL (555871 rows; map DR_USA_Intersection_GL.osm);
    1457 interaction cases, 42548 frames (those at most 6 s before the first arrival);
    theta by IOC on 244 decision-free merging segments; reaction time by grid search
    on the logistic loss; fitted: wait_weight, occupancy_weight, headway_s, wait_headway_s,
    belief_intercept, belief_gap, belief_d_target, belief_v_target, belief_d_interacting,
    belief_v_interacting, asc_yield, temperature, alpha, beta, gamma, delta, u0, belief_a_interacting,
    inertia; route model on 1770097 samples of vehicles on the circulating paths'
  date: '2026-12-20'
  command: 'cpt-predictor train --map interaction/maps/DR_USA_Intersection_GL.osm
    --tracks interaction/recorded_trackfiles/DR_USA_Intersection_GL/vehicle_tracks_{000..019}.csv
    --base config/cpt_params_paper.yaml --max-lead-s 6 --out config/cpt_params_junction.yaml
    --workers 1 --no-progress; then cpt.lapse set to 0.02 by hand - the smallest lapse
    that rules out p(true) < 0.01 (lapse/2 = 0.01), measured by 5-fold file-CV of
    this recipe on GL 000-019 (p_pass(lapse) = lapse/2 + (1-lapse) p_pass(0) exactly)
    - node pairs 0.806 / 0.476 -> 0.422, p(true) < 0.01 3.28 % -> 0; harness-like
    frames 0.934 / 0.148 -> 0.153 (logistic 0.163). The node-pair optimum on the other
    folds is 0.05 or more (0.400) but leaves the harness frames 0.0003 above the logistic,
    too thin. scripts/score_conflicts.py --folds 5 [--node-pairs], docs/evaluation.md
    Junctions; the train_* metrics are without the lapse; then interaction.yield_ttc
    fitted by scripts/fit_ttc_yield.py (lapse 0.02, cap 10 s, harness-like frames
    <= 6 s of every file''s cross-validated predictions: slope 0.075074 /s times T;
    the folds'' slopes 0.066-0.086) - by 5-fold file-CV, each fold''s slope fitted
    on the other folds: harness-like frames 0.934 / 0.153 -> 0.941 / 0.147 (logistic
    0.931 / 0.163), >= 2 s 0.875 -> 0.890, node pairs 0.806 / 0.422 -> 0.840 / 0.413
    (docs/model.md section 9, docs/evaluation.md Junctions)'
  metrics:
    cases: 1457.0
    frames: 42548.0
    frames_pass_fraction: 0.2865469587289649
    segments_used: 244.0
    train_success_rate: 0.9446977531258813
    train_log_loss: 0.13425107565539196
    route_samples: 1770097.0
    train_seconds: 750.2454965479992

"""Parameter recovery: drivers of the synthetic generator decide with a known CPT model; the fit finds it.

The generator samples each pass/yield decision once per pair, at its decision moment, from
Pr(a_p) of a known model (alpha = 0.7, gamma = 0.55).  The test replays the generated track file
through the predictor core (the code path of the node and ``predict``), takes the window of each
sampled decision, computes the utilities with the known theta (step 1 is tested separately, in
test_utility_ioc.py) and fits alpha and gamma by the logistic regression of step 2.

Tolerance: about 200 Bernoulli decisions identify gamma only loosely, so the test measures the
estimator's own spread by a parametric bootstrap (labels resampled from the true probabilities on
the same windows, refitted) and asserts the estimate is within 3.5 bootstrap standard deviations
of the truth (plus 0.02 for the windows of the generator and the predictor, which differ by up to
0.02 in Pr(a_p): the generator's paths are its own lanelet centerlines, the predictor's are smoothed).
A wrong model (e.g. the other weighting mode, or a broken fit) lands far outside that band.
"""

import csv
from dataclasses import replace

import numpy as np
import pytest
from offline_support import replay_tracks

from cpt_predictor import cli
from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.model.decision import CptParameters
from cpt_predictor.model.model_file import load_model, save_model
from cpt_predictor.pair.cpt_fit import fit_cpt
from cpt_predictor.pair.pair_model import pair_inputs, predict_from_inputs
from cpt_predictor.scene.scene import Scene

TRUE_ALPHA, TRUE_GAMMA = 0.7, 0.55


@pytest.fixture(scope="module")
def decisions(tmp_path_factory):
    d = tmp_path_factory.mktemp("recovery")
    shipped = load_model("config/cpt_params_paper.yaml")  # the paper's model: alpha and gamma to recover
    truth = replace(
        shipped,
        cpt=CptParameters(alpha=TRUE_ALPHA, gamma=TRUE_GAMMA),
        utility=replace(shipped.utility, theta=(0.15, 0.05, 0.05, -0.2)),
    )
    save_model(truth, d / "truth.yaml")
    assert cli.main(["simulate", "--out", str(d), "--seed", "1", "--duration", "1800", "--rate", "0.1",
                     "--model", str(d / "truth.yaml")]) == 0
    scene = Scene.from_map(d / "map.osm")
    keys, w, _, _ = replay_tracks(scene.zones, read_tracks(d / "vehicle_tracks_000.csv"))
    index = {(k.t_ms, k.target_id, k.interacting_id): i for i, k in enumerate(keys)}
    rows, labels, p_gen = [], [], []
    with open(d / "decisions.csv", newline="") as f:
        for r in csv.DictReader(f):
            i = index.get((int(r["timestamp_ms"]), r["target_id"], r["interacting_id"]))
            if r["kind"] == "sampled" and i is not None:
                rows.append(i)
                labels.append(r["decision"] == "pass")
                p_gen.append(float(r["p_pass"]))
    inputs = pair_inputs(w.subset(np.array(rows)), truth.utility)
    return truth, inputs, np.array(labels), np.array(p_gen)


@pytest.mark.timeout(600)
def test_predictor_windows_reproduce_the_generators_probabilities(decisions):
    truth, inputs, labels, p_gen = decisions
    assert len(labels) >= 150
    p = predict_from_inputs(inputs, truth.cpt).p_pass
    assert np.max(np.abs(p - p_gen)) < 0.05


@pytest.mark.timeout(600)
def test_alpha_gamma_recovered_within_bootstrap_tolerance(decisions):
    truth, inputs, labels, _ = decisions
    fit = fit_cpt(inputs, labels, CptParameters())
    p_true = predict_from_inputs(inputs, truth.cpt).p_pass
    rng = np.random.default_rng(0)
    boot = np.array([
        [(f := fit_cpt(inputs, rng.uniform(size=len(p_true)) < p_true, CptParameters(), starts=2)).params.alpha,
         f.params.gamma]
        for _ in range(25)
    ])
    sd = boot.std(axis=0)
    assert abs(fit.params.alpha - TRUE_ALPHA) < 3.5 * sd[0] + 0.02, (fit.params, sd)
    assert abs(fit.params.gamma - TRUE_GAMMA) < 3.5 * sd[1] + 0.02, (fit.params, sd)
    # The estimator is informative: its spread is well inside the parameter range.
    assert sd[0] < 0.2

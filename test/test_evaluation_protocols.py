import numpy as np
import pytest
from evaluation_synthetic import synthetic_frames

from cpt_predictor.data.frames import FrameSet
from cpt_predictor.evaluation.metrics import METRIC_NAMES
from cpt_predictor.evaluation.models import ABLATIONS, DEFAULT_MODELS, MODEL_FACTORIES, resolve_models
from cpt_predictor.evaluation.pairs import n_groups, pair_codes
from cpt_predictor.evaluation.protocols import (
    CROSS,
    CURVE,
    EXP1,
    EXP2,
    EvaluationPlan,
    cross_scenario,
    curve_sizes,
    data_efficiency,
    experiment_by_pair,
    experiment_shuffled_frames,
    run_evaluation,
)


def _keys(frames, by="pair"):
    if by == "target":
        return set(zip(frames.file.tolist(), frames.target_id.tolist(), strict=True))
    return set(zip(frames.file.tolist(), frames.zone_id.tolist(), frames.target_id.tolist(),
                   frames.interacting_id.tolist(), strict=True))


class Recorder:
    """A model that remembers what it was trained and tested on and predicts 0.7 everywhere."""

    log: list = []

    def __init__(self, seed):
        self.seed = seed

    def fit(self, frames):
        self.train = frames
        return self

    def predict_proba(self, frames):
        Recorder.log.append((self.seed, self.train, frames))
        return np.full(len(frames), 0.7)


@pytest.fixture
def recorder():
    Recorder.log = []
    return {"rec": Recorder}


def test_experiment1_folds_are_disjoint_by_pair_and_cover_every_frame(recorder):
    frames = synthetic_frames(n_pairs=23, seed=0)
    res = experiment_by_pair(frames, recorder, k=5, seed=7)
    assert len(res.rows) == 5 and len(Recorder.log) == 5
    seen = []
    for _, train, test in Recorder.log:
        assert not (_keys(train) & _keys(test))  # no test pair in training
        assert len(train) + len(test) == len(frames)
        seen.extend(zip(test.file.tolist(), test.case_index.tolist(), test.t_ms.tolist(), strict=True))
    assert len(seen) == len(set(seen)) == len(frames)  # every frame tested exactly once
    assert [r["fold"] for r in res.rows] == list(range(5))
    assert [r["seed"] for r in res.rows] == [7, 8, 9, 10, 11]
    assert {r["n_test_pairs"] for r in res.rows} <= {4, 5} and sum(r["n_test_pairs"] for r in res.rows) == 23


def test_experiment1_by_target_keeps_both_pairs_of_a_target_together(recorder):
    a = synthetic_frames(n_pairs=12, seed=0)
    b = synthetic_frames(n_pairs=12, seed=1)
    b.interacting_id = b.interacting_id + 5000  # the same 12 targets, each with a second interacting car
    frames = FrameSet.concat([a, b])
    assert n_groups(frames, "pair") == 2 * n_groups(frames, "target")
    experiment_by_pair(frames, recorder, k=3, by="target")
    for _, train, test in Recorder.log:
        assert not (_keys(train, "target") & _keys(test, "target"))
    Recorder.log = []
    experiment_by_pair(frames, recorder, k=3, by="pair")
    leaks = [bool(_keys(train, "target") & _keys(test, "target")) for _, train, test in Recorder.log]
    assert any(leaks)  # by pair, a target's other pair can sit in training


def test_pair_codes_survive_concatenation_with_repeated_case_index():
    a = synthetic_frames(n_pairs=4, seed=0, file_prefix="a")
    b = synthetic_frames(n_pairs=4, seed=1, file_prefix="b")
    both = FrameSet.concat([a, b])
    assert np.array_equal(np.unique(both.case_index), np.unique(a.case_index))
    assert n_groups(both) == 8
    with pytest.raises(ValueError, match="group frames by"):
        pair_codes(both, by="file")


def test_experiment2_shuffles_frames_and_leaks_pairs(recorder):
    frames = synthetic_frames(n_pairs=20, seed=0)
    res = experiment_shuffled_frames(frames, recorder, test_fraction=0.2, seed=0, repeats=2)
    assert len(res.rows) == 2
    for _, train, test in Recorder.log:
        assert len(test) == round(0.2 * len(frames)) and len(train) + len(test) == len(frames)
        ids_train = set(zip(train.case_index.tolist(), train.t_ms.tolist(), strict=True))
        ids_test = set(zip(test.case_index.tolist(), test.t_ms.tolist(), strict=True))
        assert not ids_train & ids_test
        assert _keys(train) & _keys(test)  # the leak experiment 2 is known for
    assert res.rows[0]["protocol"] == EXP2


def test_cross_scenario_trains_on_all_of_one_set_and_tests_on_the_other(recorder):
    a, b = synthetic_frames(n_pairs=6, seed=0, file_prefix="a"), synthetic_frames(n_pairs=5, seed=1, file_prefix="b")
    res = cross_scenario(a, b, recorder, seed=3, detail="A -> B")
    (_, train, test), = Recorder.log
    assert train is a and test is b
    row, = res.rows
    assert row["protocol"] == CROSS and row["detail"] == "A -> B" and row["n_train"] == len(a)
    assert row["n_test"] == len(b) and row["n_train_pairs"] == 6 and row["n_test_pairs"] == 5


def test_curve_sizes():
    assert curve_sizes(16, (5, 10, 20, 40, None)) == [5, 10, 16]
    assert curve_sizes(40, (5, 40, None)) == [5, 40]
    with pytest.raises(ValueError, match=">= 1"):
        curve_sizes(10, (0,))


def test_data_efficiency_holds_out_test_pairs_and_nests_training_sets(recorder):
    frames = synthetic_frames(n_pairs=20, seed=0)
    res = data_efficiency(frames, recorder, sizes=(2, 5, 40, None), repeats=2, test_fraction=0.2, seed=0)
    assert [r["n_train_pairs"] for r in res.rows] == [2, 5, 16, 2, 5, 16]
    assert all(r["n_test_pairs"] == 4 for r in res.rows)
    by_repeat = {}
    for (_, train, test), row in zip(Recorder.log, res.rows, strict=True):
        assert not (_keys(train) & _keys(test))
        by_repeat.setdefault(row["fold"], []).append((_keys(train), _keys(test)))
    for sets in by_repeat.values():
        assert sets[0][0] < sets[1][0] < sets[2][0]  # nested training pairs
        assert sets[0][1] == sets[1][1] == sets[2][1]  # one test set per repeat
    assert by_repeat[0][0][1] != by_repeat[1][0][1]  # repeats hold out different pairs


def test_run_evaluation_rows_hold_every_metric_and_n_fits_is_exact(recorder):
    frames = synthetic_frames(n_pairs=18, seed=0)
    cross = synthetic_frames(n_pairs=6, seed=1, file_prefix="x")
    factories = {"ttc": MODEL_FACTORIES["ttc"], "logistic": MODEL_FACTORIES["logistic"], **recorder}
    plan = EvaluationPlan(folds=3, curve_sizes=(5, None), curve_repeats=2, curve_models=("ttc", "rec"))
    calls = []
    res = run_evaluation(frames, factories, plan, cross, on_fit=calls.append)
    assert len(calls) == len(res.rows) == plan.n_fits(n_groups(frames), factories, cross=True)
    assert res.protocols() == [EXP1, EXP2, CROSS, CURVE]
    assert res.models(CURVE) == ["ttc", "rec"]
    for row in res.rows:
        for m in METRIC_NAMES:
            assert isinstance(row[m], float)
    y, p, t = res.pooled(EXP1, "ttc")
    assert y.size == p.size == t.size == len(frames)


def test_a_model_returning_garbage_is_named():
    class Bad:
        def fit(self, frames):
            return self

        def predict_proba(self, frames):
            return np.full(len(frames) + 1, 0.5)

    with pytest.raises(ValueError, match="model 'bad' returned p_pass of shape"):
        experiment_by_pair(synthetic_frames(n_pairs=6), {"bad": lambda seed: Bad()}, k=2)


def test_registry_names_and_cpt_models():
    assert list(MODEL_FACTORIES) == ["ttc", "logistic", "logistic_gap", "lstm", "cpt", "eut_interactive",
                                     *(f"ablation_{a}" for a in ABLATIONS), "eut", "cpt_rank", "cpt_eq12", "cpt_full"]
    assert not any(m.startswith("ablation_") for m in DEFAULT_MODELS)
    with pytest.raises(ValueError, match="unknown model 'cpt_interactive'"):
        resolve_models(["cpt_interactive"])
    with pytest.raises(ValueError, match="given twice"):
        resolve_models(["ttc", "ttc"])
    frames = synthetic_frames(n_pairs=6)
    for name in ("eut", "cpt_rank", "cpt_eq12", "eut_interactive", "ablation_no_wait"):
        model = resolve_models([name])[name](0).fit(frames)
        p = model.predict_proba(frames)
        assert p.shape == (len(frames),) and np.all((p >= 0) & (p <= 1))
    assert resolve_models(["eut"])["eut"](0).fit(frames).params.alpha == 1.0
    assert list(resolve_models(["logistic", "ttc"])) == ["logistic", "ttc"]


def test_cpt_against_eut_reports_the_test_and_a_bootstrap():
    from cpt_predictor.evaluation.cpt_vs_eut import CPT_EXTRA, cpt_vs_eut

    res = cpt_vs_eut(synthetic_frames(n_pairs=8), n_boot=2, seed=1, frame_stride=1)
    assert res.cpt_loss <= res.eut_loss + 1e-9  # CPT nests EUT and starts from its optimum
    assert 0.0 <= res.p_frames <= res.p_targets <= 1.0
    assert set(res.bootstrap) == set(CPT_EXTRA) and all(len(v) == 2 for v in res.bootstrap.values())
    lo, hi = res.interval("gamma")
    assert 0.28 <= lo <= hi <= 1.0
    text = "\n".join(res.lines())
    assert "LR statistic" in text and "Bootstrap by target (2 replicates)" in text

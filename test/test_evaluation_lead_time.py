"""Tables by time to the first passage: one frame per pair, bootstrap intervals, near-certain mistakes."""

import numpy as np
import pytest

from cpt_predictor.evaluation.lead_time import (
    bootstrap_interval,
    certain_mistakes,
    frames_at_lead_time,
    lead_time_rows,
    per_pair_table,
    score_table,
)


def test_one_frame_per_pair_closest_to_the_lead_time():
    codes = np.array([0, 0, 0, 1, 1, 2])
    tta = np.array([2.1, 2.0, 1.9, 2.04, 3.0, 5.0])
    assert frames_at_lead_time(codes, tta, 2.0).tolist() == [1, 3]
    assert frames_at_lead_time(codes, tta, 7.0).size == 0


def test_scores_and_intervals():
    y = np.array([True, False, True, False])
    p = np.array([0.9, 0.005, 0.7, 0.2])
    assert certain_mistakes(y, p) == 0.0 and certain_mistakes(y, 1 - p) == 0.25
    (a0, a1), (l0, l1) = bootstrap_interval(y, p, n_boot=200)
    assert 0.0 <= a0 <= 1.0 <= a1 + 1e-12 and l0 <= -np.mean(np.log([0.9, 0.995, 0.7, 0.8])) <= l1
    rows = lead_time_rows(np.array([0.5, 1.5, 7.0, 3.0]))
    assert [r[0] for r in rows] == ["0-1 s", "1-2 s", "2-3 s", "3-4 s", "4-6 s", ">= 6 s"]
    table = score_table(y, {"m": p, "yield": np.zeros(4)}, rows)
    assert table[2].startswith("| 0-1 s | 1 | 1.000 / 0.105 / 0.00 % | 0.000 / 34.539 / 100.00 %")
    lines = per_pair_table(y, {"m": p}, np.arange(4), np.array([1.0, 1.0, 2.0, 3.0]), n_boot=50)
    assert lines[2].startswith("| 1 s | 2 |") and lines[-1].startswith("| 4 s | 0 | -")


@pytest.mark.parametrize("k", [1, 31])
def test_folds_need_two_to_n_files(k):
    from cpt_predictor.evaluation.nested import file_folds

    with pytest.raises(ValueError, match="folds need"):
        file_folds(30, k)
    assert [f.tolist() for f in file_folds(5, 2)] == [[0, 2, 4], [1, 3]]


def test_the_nested_report_has_every_table_and_writes_the_predictions(tmp_path):
    import gzip

    from evaluation_synthetic import synthetic_frames

    from cpt_predictor.data.passages import PairPassages
    from cpt_predictor.evaluation.nested import NestedResults, NodePairs, report_lines, write_results
    from cpt_predictor.pair.pair_model import PairWindows

    frames = synthetic_frames(n_pairs=12)
    n = len(frames)
    rng = np.random.default_rng(0)
    preds = {"cpt": rng.uniform(0, 1, n), "logistic": rng.uniform(0, 1, n), "always_yield": np.zeros(n)}
    m = 40
    w = PairWindows(frames.s_T[:m], frames.v_T[:m], frames.s_I[:m], frames.v_I[:m], frames.stop_line_s[:m])
    cat = np.where(np.arange(m) % 2 == 0, "both_reach", "interacting_leaves")
    passages = PairPassages(np.ones(m, bool), np.arange(m) % 3 == 0, np.zeros(m), frames.time_to_arrival_s[:m], cat,
                            np.zeros(m), np.zeros(m))
    node = NodePairs("f.csv", frames.zone_id[:m], frames.target_id[:m], frames.interacting_id[:m], frames.t_ms[:m],
                     w, passages)
    results = NestedResults(frames, preds, np.arange(n) % 2, node, {k: v[:m] for k, v in preds.items()},
                            np.full(m, 0.1), 2)
    text = "\n".join(report_lines(results, {"command": "`test`"}))
    for expected in ("| all |", ">= 2 s, T before its line", "| 4-6 s |", "| 1 s |", "interacting_leaves",
                     "logistic", "always_yield"):
        assert expected in text
    write_results(results, tmp_path)
    with gzip.open(tmp_path / "frames.csv.gz", "rt") as f:
        assert len(f.read().splitlines()) == n + 1
    assert (tmp_path / "report.md").read_text().startswith("# Nested cross-validation by recording file (2 folds)")

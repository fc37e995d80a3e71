"""scripts/score_conflicts.py: labelled frames matched to predict's rows, coverage and the tables (synthetic)."""

import importlib.util
import pickle
from pathlib import Path

import numpy as np

from cpt_predictor.data.conflict_labels import ConflictLabels

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("score_conflicts", ROOT / "scripts" / "score_conflicts.py")
score = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(score)

HEAD = "file,timestamp_ms,target_id,interacting_id,p_pass,ttc_target,ttc_interacting,s_target,s_interacting\n"
TRACK_HEAD = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n"


def _labels(name: str, t_ms, target, interacting, label_pass, lead) -> ConflictLabels:
    n = len(t_ms)
    return ConflictLabels(name, np.array(t_ms), np.array(target), np.array(interacting), np.array(label_pass),
                          np.array(lead, dtype=float), np.zeros(n), np.zeros(n), np.zeros(n, dtype=int),
                          np.array(["crossing"] * n), n_pairs=len(set(zip(target, interacting, strict=True))))


def _write(tmp: Path, name: str, rows: list[str], speeds: dict[tuple[int, int], float]) -> Path:
    preds = tmp / "preds"
    preds.mkdir(exist_ok=True)
    (preds / f"{name}.predictions.csv").write_text(HEAD + "".join(r + "\n" for r in rows))
    track = tmp / f"{name}.csv"
    lines = [f"{tid},{t // 100},{t},car,0,0,{v},0,0,4,2" for (tid, t), v in sorted(speeds.items())]
    track.write_text(TRACK_HEAD + "".join(line + "\n" for line in lines))
    return track


def test_coverage_success_and_baselines(tmp_path, capsys):
    # file a: pair (1, 2) labelled pass at 3 frames, the middle one has no row; pair (3, 2) yield, one frame
    a = _labels("a.csv", [100, 200, 300, 300], [1, 1, 1, 3], [2, 2, 2, 2], [True, True, True, False],
                [2.5, 2.4, 0.5, 1.0])
    track_a = _write(tmp_path, "a", ["a,100,1,2,0.9,2.0,5.0,-10,-40", "a,300,1,2,0.995,0.3,4.0,-1,-30",
                                     "a,300,3,2,0.2,6.0,4.0,-20,-30", "a,300,9,2,0.5,1,1,-1,-1"],
                     {(1, 100): 5.0, (1, 200): 5.0, (1, 300): 5.0, (2, 100): 8.0, (2, 200): 8.0, (2, 300): 8.0,
                      (3, 300): 3.0})
    # file b: pair (5, 6) yield, predicted wrongly (p_pass 0.995: p(true) < 0.01)
    b = _labels("b.csv", [100, 200], [5, 5], [6, 6], [False, False], [3.0, 2.9])
    track_b = _write(tmp_path, "b", ["b,100,5,6,0.995,4.0,3.0,-20,-30", "b,200,5,6,0.995,4.0,3.0,-20,-29"],
                     {(5, 100): 5.0, (5, 200): 5.0, (6, 100): 10.0, (6, 200): 10.0})
    cache = tmp_path / "labels.pkl"
    cache.write_bytes(pickle.dumps({"a.csv": a, "b.csv": b}))
    assert score.main(["unused.osm", "--tracks", str(track_a), str(track_b), "--predictions",
                       str(tmp_path / "preds"), "--labels-cache", str(cache), "--folds", "2"]) == 0
    out = capsys.readouterr().out
    assert "harness-like labels (all pairs, frames at most 6 s before the first passage): 3 pairs in 2 files" in out
    assert "6 labelled frames; coverage 0.833" in out
    table = [line.split(" | ") for line in out.splitlines() if line.startswith("| ")]
    rows = {cells[0].strip("| "): cells[1:] for cells in table}
    # all (column 7): 5 covered frames; the predictions right on file a's 3, wrong on b's 2
    assert rows["predictions"][6].startswith("0.600 / ")
    assert rows["predictions"][-1].strip(" |") == "0.4000"  # b's two frames: p(true) = 0.005
    assert rows["coverage"][0] == "1.000" and rows["coverage"][2] == "0.667"  # 2-3 s: 2 of 3 frames covered
    # the TTC rule from the rows' TTCs: right on all five
    assert rows["TTC rule"][6].startswith("1.000 / ")
    assert rows["always yield"][6].startswith("0.600 / ")
    # the logistic: file a predicted by the fit on b (yields only: its base rate, yield) -> 1 of a's 3
    assert len(rows["logistic (2 folds by file)"]) == 9
    # per pair: (3, 2) at 1.0 s (right; (1, 2) at 0.5 s is too far from 1 s), (5, 6) at 3.0 s (wrong)
    assert "predictions: 1 s: 1.000 (n=1), 2 s: -, 3 s: 0.000 (n=1), 4 s: -" in out


def test_max_lead_keeps_the_frames_near_the_first_passage(tmp_path, capsys):
    a = _labels("a.csv", [100, 200, 300], [1, 1, 1], [2, 2, 2], [True, True, True], [7.0, 6.0, 0.5])
    track_a = _write(tmp_path, "a", ["a,100,1,2,0.1,2.0,5.0,-10,-40", "a,300,1,2,0.9,0.3,4.0,-1,-30"],
                     {(1, t): 5.0 for t in (100, 200, 300)} | {(2, t): 8.0 for t in (100, 200, 300)})
    cache = tmp_path / "labels.pkl"
    cache.write_bytes(pickle.dumps({"a.csv": a}))
    assert score.main(["unused.osm", "--tracks", str(track_a), "--predictions", str(tmp_path / "preds"),
                       "--labels-cache", str(cache), "--max-lead-s", "inf"]) == 0
    assert "(all pairs): 1 pairs in 1 files" in capsys.readouterr().out
    assert score.main(["unused.osm", "--tracks", str(track_a), "--predictions", str(tmp_path / "preds"),
                       "--labels-cache", str(cache)]) == 0
    out = capsys.readouterr().out
    # the frame 7 s before is left out; of the other two, the one at 300 ms has a row (right)
    assert "frames at most 6 s before the first passage): 1 pairs in 1 files" in out
    assert "2 labelled frames; coverage 0.500" in out


def test_each_side_keeps_the_last_before_and_the_first_after():
    from cpt_predictor.data.conflict_labels import _each_side

    def pair(t_target, t_interacting, rule=7, lanelet=70):
        return (t_target, t_interacting, rule, "crossing", (0.0, 0.0), lanelet)

    pairs = {(1, 10): pair(5000, 1000), (1, 11): pair(5000, 3000),  # two before T: the later one kept
             (1, 12): pair(5000, 6000), (1, 13): pair(5000, 9000),  # two after T: the earlier one kept
             (1, 14): pair(5000, 2000, lanelet=71),                  # another right-of-way lanelet: its own side
             (2, 10): pair(500, 1000)}                               # another target
    assert set(_each_side(pairs)) == {(1, 11), (1, 12), (1, 14), (2, 10)}

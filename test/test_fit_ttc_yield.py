"""scripts/fit_ttc_yield.py: the TTC yield constant's slope fitted per fold on the other folds' frames (synthetic)."""

import importlib.util
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_score_conflicts import _labels

from cpt_predictor.model.model_file import default_model_path, load_model, save_model
from cpt_predictor.pair.cpt_fit import fit_ttc_yield_slope

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fit_ttc_yield", ROOT / "scripts" / "fit_ttc_yield.py")
script = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(script)

HEAD = "file,timestamp_ms,target_id,interacting_id,p_pass,v_pass,v_yield,ttc_target\n"


def test_each_fold_gets_the_slope_of_the_other_folds_frames(tmp_path, capsys):
    rng = np.random.default_rng(3)
    base = load_model(default_model_path("junction"))
    base = replace(base, interaction=replace(base.interaction, yield_ttc=0.0))
    models, labels, tracks, frames = [], {}, [], {}
    (tmp_path / "preds").mkdir()
    for k, name in enumerate(("a", "b")):
        model = replace(base, cpt=replace(base.cpt, temperature=10.0 * (k + 1), lapse=0.0))
        save_model(model, tmp_path / f"fold{k}.yaml")
        models.append(str(tmp_path / f"fold{k}.yaml"))
        n = 400
        margin, ttc = rng.normal(0, 2, n), rng.uniform(0, 15, n)
        y = rng.random(n) < 1 / (1 + np.exp(-(margin - (0.05 + 0.1 * k) * np.minimum(ttc, 10))))
        t = 100 * np.arange(1, n + 1)
        v_yield = rng.normal(0, 5, n)
        v_pass = v_yield + margin * model.cpt.temperature
        rows = [f"{name},{t[i]},1,2,0.5,{float(v_pass[i])!r},{float(v_yield[i])!r},{float(ttc[i])!r}" for i in range(n)]
        (tmp_path / "preds" / f"{name}.predictions.csv").write_text(HEAD + "".join(r + "\n" for r in rows))
        labels[f"{name}.csv"] = _labels(f"{name}.csv", t.tolist(), [1] * n, [2] * n, y.tolist(), [3.0] * n)
        tracks.append(str(tmp_path / f"{name}.csv"))
        frames[k] = (margin, ttc, y)
    cache = tmp_path / "labels.pkl"
    cache.write_bytes(pickle.dumps(labels))
    args = ["unused.osm", "--tracks", *tracks, "--predictions", str(tmp_path / "preds"), "--fold-models", *models,
            "--labels-cache", str(cache), "--out-folds", str(tmp_path / "out"), "--model", models[0],
            "--out", str(tmp_path / "all.yaml")]
    assert script.main(args) == 0
    for k in (0, 1):
        other = frames[1 - k]
        fitted = load_model(tmp_path / "out" / f"fold{k}.yaml")
        expected = fit_ttc_yield_slope(*other, lapse=0.0, cap_s=10.0) * (10.0 * (k + 1))
        assert fitted.interaction.yield_ttc == pytest.approx(expected, rel=1e-6)
        assert fitted.interaction.yield_ttc_cap_s == 10.0 and fitted.cpt.lapse == 0.0
    slope = [load_model(tmp_path / "out" / f"fold{k}.yaml").interaction.yield_ttc / (10.0 * (k + 1)) for k in (0, 1)]
    assert slope[0] > slope[1]  # fold 0's from file b's frames (generated with 0.15 /s), fold 1's from a's (0.05 /s)
    assert load_model(tmp_path / "all.yaml").interaction.yield_ttc > 0
    with pytest.raises(SystemExit):  # fold models that already carry the term are refused
        script.main([*args[:7], str(tmp_path / "out" / "fold0.yaml"), str(tmp_path / "out" / "fold1.yaml"),
                     *args[9:]])
    assert "without a TTC yield constant" in capsys.readouterr().err

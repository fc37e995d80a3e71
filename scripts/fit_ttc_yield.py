#!/usr/bin/env python3
"""Fit the TTC yield constant (``interaction.yield_ttc``) on cross-validated predictions: a post-fit step.

The term enters after the utilities (V(a_y) + yield_ttc min(TTC_T, cap), ``model.decision.ttc_yield_constant``),
so it can be fitted on the fold predictions of ``scripts/cv_predict_by_file.sh`` alone, as the lapse was: each
frame's margin (V(a_p) - V(a_y)) / T comes from its CSV row and its fold model's temperature, and only the slope
is fitted (``pair.cpt_fit.fit_ttc_yield_slope``, in logit units per second; the file holds slope * T).  The frames
are the harness-like labels (``data.conflict_labels``, at most ``--max-lead-s`` before the first passage, as
``scripts/score_conflicts.py``).

* ``--out-folds DIR``: every fold model again with the lapse and the slope fitted on the OTHER folds' frames
  (nested: predict each fold's files with its model and score them, docs/evaluation.md "Junctions");
* ``--model BASE --out FILE``: BASE with the lapse and the slope fitted on all folds' frames (the shipped file).

    python scripts/fit_ttc_yield.py MAP --tracks T.csv ... --predictions CV/preds --fold-models CV/fold{0..4}.yaml
        --labels-cache labels.pkl --lapse 0.02 --out-folds CV2 [--model BASE.yaml --out NEW.yaml]

The predictions must be made without the term (``yield_ttc`` 0): their V(a_y) is then the model's without it.
"""

from __future__ import annotations

import argparse
import csv
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np


def frame_margins(tracks: list[str], labels: dict, predictions: Path, temperatures: list[float], max_lead_s: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(margin, ttc_target, label_pass, fold) of the labelled frames with a prediction (sorted files round robin)."""
    out: list[list] = [[], [], [], []]
    for i, f in enumerate(sorted(tracks)):
        k = i % len(temperatures)
        lab = labels[Path(f).name]
        rows = {}
        with open(predictions / f"{Path(f).stem}.predictions.csv", newline="") as fh:
            reader = csv.reader(fh)
            head = next(reader)
            c = {n: head.index(n) for n in ("timestamp_ms", "target_id", "interacting_id", "v_pass", "v_yield",
                                             "ttc_target")}
            for r in reader:
                rows[(int(r[c["timestamp_ms"]]), r[c["target_id"]], r[c["interacting_id"]])] = (
                    float(r[c["v_pass"]]), float(r[c["v_yield"]]), float(r[c["ttc_target"]]))
        for j in np.flatnonzero(lab.time_to_first_s <= max_lead_s):
            row = rows.get((int(lab.t_ms[j]), str(lab.target_id[j]), str(lab.interacting_id[j])))
            if row is None:
                continue
            out[0].append((row[0] - row[1]) / temperatures[k])
            out[1].append(row[2])
            out[2].append(bool(lab.label_pass[j]))
            out[3].append(k)
    return tuple(np.array(c) for c in out)  # type: ignore[return-value]


def with_term(model, slope: float, lapse: float, cap_s: float, note: str):
    """``model`` with yield_ttc = slope * T, the cap and the lapse; the provenance says how."""
    from cpt_predictor.model.mode_parameters import Provenance

    interaction = replace(model.interaction, yield_ttc=slope * model.cpt.temperature, yield_ttc_cap_s=cap_s)
    pv = model.provenance
    return replace(model, cpt=replace(model.cpt, lapse=lapse), interaction=interaction,
                   provenance=Provenance(data=pv.data, date=pv.date, command=f"{pv.command}; then {note}",
                                         metrics=pv.metrics))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("map")
    ap.add_argument("--tracks", nargs="+", required=True)
    ap.add_argument("--predictions", required=True, type=Path, help="the fold predictions (made with yield_ttc 0)")
    ap.add_argument("--fold-models", nargs="+", required=True, help="fold 0..K-1's model files, in order")
    ap.add_argument("--labels-cache", help="the labels pickle of scripts/score_conflicts.py (read, written if new)")
    ap.add_argument("--max-lead-s", type=float, default=6.0)
    ap.add_argument("--lapse", type=float, default=0.0, help="the lapse the models carry, fitted with (default 0)")
    ap.add_argument("--cap-s", type=float, default=10.0, help="the TTC's cap (default 10 s, the utility's lookahead)")
    ap.add_argument("--out-folds", type=Path, help="write the fold models with their nested slopes here")
    ap.add_argument("--model", help="the model fitted on all the files (with --out)")
    ap.add_argument("--out", help="write --model with the slope fitted on every fold's frames here")
    a = ap.parse_args(argv)
    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.model.model_file import load_model, save_model
    from cpt_predictor.pair.cpt_fit import cross_entropy, fit_ttc_yield_slope

    cache = Path(a.labels_cache) if a.labels_cache else None
    labels = pickle.loads(cache.read_bytes()) if cache and cache.exists() else {}
    missing = [f for f in a.tracks if Path(f).name not in labels]
    if missing:
        from cpt_predictor.data.conflict_labels import conflict_labels
        from cpt_predictor.scene.map_loading import load_lanelet_map

        lanelet_map = load_lanelet_map(a.map)
        for f in missing:
            labels[Path(f).name] = conflict_labels(lanelet_map, read_tracks(f), Path(f).name)
        if cache:
            cache.write_bytes(pickle.dumps(labels))
    folds = [load_model(m) for m in a.fold_models]
    carrying = [m for m, model in zip(a.fold_models, folds, strict=True)
                if model.interaction is None or model.interaction.yield_ttc != 0.0]
    if carrying:
        ap.error(f"{carrying[0]}: the fold models must be interactive and without a TTC yield constant (yield_ttc 0): "
                 "the margins are read from their predictions' V(a_y)")
    margin, ttc, y, fold = frame_margins(a.tracks, labels, a.predictions, [m.cpt.temperature for m in folds],
                                         a.max_lead_s)
    print(f"{len(y)} labelled frames with a prediction (at most {a.max_lead_s:g} s before the first passage), "
          f"lapse {a.lapse:g}, TTC cap {a.cap_s:g} s")
    note = (f"interaction.yield_ttc fitted by scripts/fit_ttc_yield.py (lapse {a.lapse:g}, cap {a.cap_s:g} s, "
            f"harness-like frames <= {a.max_lead_s:g} s")
    for k, model in enumerate(folds):
        train, test = fold != k, fold == k
        b = fit_ttc_yield_slope(margin[train], ttc[train], y[train], a.lapse, a.cap_s)
        tau = np.minimum(ttc[test], a.cap_s)
        print(f"fold {k}: slope {b:.6f} /s on the other folds' {int(train.sum())} frames (yield_ttc "
              f"{b * model.cpt.temperature:.4f} at T {model.cpt.temperature:.4f}); its {int(test.sum())} frames' "
              f"log loss {cross_entropy(margin[test], y[test], a.lapse):.4f} -> "
              f"{cross_entropy(margin[test] - b * tau, y[test], a.lapse):.4f}")
        if a.out_folds:
            a.out_folds.mkdir(parents=True, exist_ok=True)
            save_model(with_term(model, b, a.lapse, a.cap_s, f"{note} of the other folds' files)"),
                       a.out_folds / f"fold{k}.yaml")
    b = fit_ttc_yield_slope(margin, ttc, y, a.lapse, a.cap_s)
    print(f"all folds: slope {b:.6f} /s on {len(y)} frames")
    if a.model and a.out:
        base = load_model(a.model)
        save_model(with_term(base, b, a.lapse, a.cap_s, f"{note} of every file's cross-validated predictions: "
                             f"slope {b:.6f} /s times T)"), a.out)
        print(f"wrote {a.out}: yield_ttc {b * base.cpt.temperature:.6f} (T {base.cpt.temperature:.6f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env bash
# Cross-validated predictions by recording file: the sorted track files dealt round robin into K folds
# (as cpt_predictor.forecast.fit.file_folds and scripts/score_conflicts.py --folds do); per fold
# `cpt-predictor train` on the other folds' files, then `cpt-predictor predict` of the fold's files with
# that model.  OUT/preds then holds every file's predictions by a model that never saw it, for
# scripts/score_conflicts.py (docs/evaluation.md, "Junctions").
#
#   bash scripts/cv_predict_by_file.sh MAP OUT K TRACK.csv ... [-- TRAIN_OPTIONS ...]
#
# OUT/fold<k>.yaml are the fold models, OUT/fold<k>.log their training's output, OUT/predict.log the
# predictions' (with `predict`'s real-time rate per fold).  An existing fold model is reused.
# CV_FOLDS="1 3" runs only those folds (e.g. two chains at once on a 2-core machine).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cli="$root/.venv/bin/cpt-predictor"
[ $# -ge 4 ] || { echo "usage: $0 MAP OUT K TRACK.csv ... [-- TRAIN_OPTIONS ...]" >&2; exit 2; }
map=$1 out=$2 k=$3
shift 3
tracks=() train_opts=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do tracks+=("$1"); shift; done
[ $# -gt 0 ] && { shift; train_opts=("$@"); }
mapfile -t sorted < <(printf '%s\n' "${tracks[@]}" | sort)
[ "${#sorted[@]}" -ge "$k" ] || { echo "$0: $k folds need at least $k track files" >&2; exit 2; }
mkdir -p "$out/preds"
folds=${CV_FOLDS:-$(seq 0 $((k - 1)))}
for f in $folds; do
  train=() test=()
  for i in "${!sorted[@]}"; do
    if [ $((i % k)) -eq "$f" ]; then test+=("${sorted[$i]}"); else train+=("${sorted[$i]}"); fi
  done
  if [ ! -s "$out/fold$f.yaml" ]; then
    echo "fold $f: training on ${#train[@]} files (load $(cut -d' ' -f1-3 /proc/loadavg))"
    "$cli" train --map "$map" --tracks "${train[@]}" --out "$out/fold$f.yaml" --no-progress "${train_opts[@]}" \
      > "$out/fold$f.log" 2>&1
  fi
  echo "fold $f: predicting ${#test[@]} files (load $(cut -d' ' -f1-3 /proc/loadavg))"
  "$cli" predict --map "$map" --model "$out/fold$f.yaml" --tracks "${test[@]}" --out "$out/preds/" --force \
    --no-progress 2>&1 | tee -a "$out/predict.log" | tail -n 1
done

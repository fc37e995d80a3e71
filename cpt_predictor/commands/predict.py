"""predict: run the CPT model over recorded track files and write one CSV row per active pair and frame."""

from __future__ import annotations

import argparse
import sys
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``predict``."""
    parser.add_argument("--map", required=True, help="Lanelet2 map (.osm); conflict zones from its RightOfWay rules")
    parser.add_argument("--tracks", required=True, nargs="+", help="INTERACTION-format track files")
    parser.add_argument("--model", help="CPT parameter file (default: the shipped config/cpt_params.yaml)")
    parser.add_argument("--paths", help="reference-path YAML file (lanelet sequences or polylines) instead of the "
                        "map's RightOfWay rules")
    parser.add_argument("--out", required=True, help="predictions CSV to write")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes for the utilities (default: all cores; 1: this process only)")
    from cpt_predictor.online.predictor import PredictorConfig

    defaults = PredictorConfig()
    parser.add_argument("--max-target-dist", type=float, default=defaults.max_target_dist_m,
                        help="a target is active at most this far (m) before its conflict point (default "
                        f"{defaults.max_target_dist_m:g}, the node's max_target_dist_m)")
    parser.add_argument("--max-interacting-dist", type=float, default=defaults.max_interacting_dist_m,
                        help="an interacting vehicle is active at most this far (m) before it (default "
                        f"{defaults.max_interacting_dist_m:g}, the node's max_interacting_dist_m)")


def run(args: argparse.Namespace) -> int:
    """Load map, model and tracks, predict, write the CSV, print the rate."""
    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.online.offline import predict_tracks, track_file_name, write_predictions_csv
    from cpt_predictor.online.predictor import PredictorConfig
    from cpt_predictor.scene.scene import Scene

    model = load_model(args.model or default_model_path())
    scene = Scene.from_yaml(args.paths, map_path=args.map) if args.paths else Scene.from_map(args.map)
    config = PredictorConfig(max_target_dist_m=args.max_target_dist, max_interacting_dist_m=args.max_interacting_dist)
    executor = None  # --workers 1: in this process (no need to import the trainer's executors)
    if args.workers != 1:
        from cpt_predictor.training import make_executor

        executor = make_executor(args.workers)
    tables = []
    t0 = time.perf_counter()
    recorded_s = 0.0
    for path in args.tracks:
        tracks = read_tracks(path)
        t_file = time.perf_counter()
        table = predict_tracks(scene.zones, model, tracks, track_file_name(path), config, executor)
        dt = time.perf_counter() - t_file
        span = (tracks.timestamp_ms.max() - tracks.timestamp_ms.min()) / 1000.0 if len(tracks) else 0.0
        recorded_s += span
        print(f"{track_file_name(path)}: {table.frames} frames, {len(table)} pair-frames, {span:.0f} s recorded, "
              f"predicted in {dt:.2f} s ({span / dt if dt > 0 else float('inf'):.0f}x real time)", file=sys.stderr)
        tables.append(table)
    if executor is not None:
        executor.shutdown()
    n = write_predictions_csv(tables, args.out)
    total = time.perf_counter() - t0
    print(f"wrote {n} rows to {args.out}; {recorded_s:.0f} s of traffic in {total:.2f} s "
          f"({recorded_s / total if total > 0 else float('inf'):.0f}x real time, reading included)")
    return 0

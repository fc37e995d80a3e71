"""predict: run the CPT model over recorded track files and write one CSV row per active pair and frame.

One ``--tracks`` file: ``--out`` is the CSV to write (overwritten), and ``--workers`` processes share
its utilities.  Several files (or ``--out`` an existing directory or ending in ``/``): ``--out`` is
a directory (created if missing) and each input gets its own ``<out>/<input name without
.csv>.predictions.csv``, byte for byte the CSV of ``predict`` on that file alone.  The files are
then one task each on the executor of ``train`` (``--workers`` local processes, default all cores,
or the Dask cluster of ``--scheduler``), each task predicting its file in one process (no pool
inside a pool).  An output that exists with other contents is left alone and that file counts as
failed unless ``--force``; one with the same contents is left as it is.  Two inputs of the same
file name are refused before any work.  A file that fails (missing, unreadable) is reported with
its name, the others are still written, and the exit code is 1.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``predict``."""
    parser.epilog = " ".join(__doc__.split("\n", 2)[2].replace("``", "").split())  # one or many files
    parser.add_argument("--map", required=True, help="Lanelet2 map (.osm); conflict zones from its RightOfWay rules")
    parser.add_argument("--tracks", required=True, nargs="+", help="INTERACTION-format track files")
    parser.add_argument("--model", help="CPT parameter file (default: the shipped one for the map's kind: "
                        "config/cpt_params.yaml at roundabouts, config/cpt_params_junction.yaml at junctions)")
    parser.add_argument("--paths", help="reference-path YAML file (lanelet sequences or polylines) instead of the "
                        "map's RightOfWay rules")
    parser.add_argument("--out", required=True, help="one track file: the predictions CSV to write; several (or "
                        "an existing directory, or a path ending in /): the output directory, one "
                        "<input name>.predictions.csv per track file")
    parser.add_argument("--workers", type=int, default=None,
                        help="local processes (default: all cores; 1: this process only); one track file: they "
                        "share its utilities; several: one file per process at a time, each file in one process")
    parser.add_argument("--scheduler", help="Dask distributed scheduler address, e.g. tcp://HOST:8786, instead of "
                        "local processes (optional extra 'distributed'; the workers must read the map and the "
                        "track paths)")
    parser.add_argument("--ego-id", default="", metavar="TRACK_ID",
                        help="treat this track as the AV: two more columns, p_pass_if_ego_yields and "
                        "p_pass_if_ego_continues, on its pairs as the interacting vehicle (nan elsewhere); the "
                        "contract's columns are unchanged")
    parser.add_argument("--force", action="store_true", help="several files: overwrite outputs that exist with "
                        "other contents (default: leave them and count that file as failed)")
    parser.add_argument("--no-progress", action="store_true", help="several files: no progress bar")
    parser.add_argument("--trajectories", metavar="FILE",
                        help="one track file: also write each pair-frame's two modes (T's passing and yielding "
                        "forecasts, as the node publishes them) to this CSV: file, timestamp_ms, target_id, "
                        "interacting_id, decision, probability, k, t_s, s, x, y (the --out CSV is unchanged)")
    from cpt_predictor.formats.modes import ModeOutput

    out = ModeOutput()
    parser.add_argument("--mode-horizon", type=float, default=out.horizon_s, metavar="S",
                        help=f"--trajectories: the modes' horizon (s, at most 30; default {out.horizon_s:g}, the "
                        "node's mode_horizon_s)")
    parser.add_argument("--mode-step", type=float, default=out.step_s, metavar="S",
                        help=f"--trajectories: the modes' step (s; the horizon a whole number of them; default "
                        f"{out.step_s:g}, the node's mode_step_s)")
    from cpt_predictor.online.predictor import PredictorConfig

    defaults = PredictorConfig()
    parser.add_argument("--max-target-dist", type=float, default=defaults.max_target_dist_m,
                        help="a target is active at most this far (m) before its conflict point (default "
                        f"{defaults.max_target_dist_m:g}, the node's max_target_dist_m)")
    parser.add_argument("--max-interacting-dist", type=float, default=defaults.max_interacting_dist_m,
                        help="an interacting vehicle is active at most this far (m) before it (default "
                        f"{defaults.max_interacting_dist_m:g}, the node's max_interacting_dist_m)")


def _directory_mode(args: argparse.Namespace) -> bool:
    """Several track files, or ``--out`` an existing directory or ending in a separator: one CSV per file."""
    import os

    out = str(args.out)
    return len(args.tracks) > 1 or os.path.isdir(out) or out.endswith(("/", os.sep))


def run(args: argparse.Namespace) -> int:
    """Load map, model and tracks, predict, write the CSV, print the rate."""
    if _directory_mode(args):
        if args.trajectories:
            raise ValueError("--trajectories takes one --tracks file (and --out a CSV file)")
        return run_many(args)
    from cpt_predictor.formats.modes import ModeOutput

    output = ModeOutput(args.mode_horizon, args.mode_step)  # a bad horizon or step: refused before any work
    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.online.offline import predict_tracks, track_file_name, write_predictions_csv
    from cpt_predictor.online.predictor import PredictorConfig
    from cpt_predictor.scene.scene import Scene

    scene = Scene.from_yaml(args.paths, map_path=args.map) if args.paths else Scene.from_map(args.map)
    model = load_model(args.model or default_model_path(scene.kind))  # the map's kind picks the shipped model
    config = PredictorConfig(max_target_dist_m=args.max_target_dist, max_interacting_dist_m=args.max_interacting_dist)
    executor = None  # --workers 1: in this process (no need to import the trainer's executors)
    if args.workers != 1 or args.scheduler:
        from cpt_predictor.executors import make_executor

        executor = make_executor(args.workers, args.scheduler)
    tables = []
    t0 = time.perf_counter()
    recorded_s = 0.0
    for path in args.tracks:
        tracks = read_tracks(path)
        t_file = time.perf_counter()
        table = predict_tracks(scene.zones, model, tracks, track_file_name(path), config, executor,
                               threads=os.cpu_count() or 1)  # in this process (--workers 1): the solver's threads
        dt = time.perf_counter() - t_file
        span = (tracks.timestamp_ms.max() - tracks.timestamp_ms.min()) / 1000.0 if len(tracks) else 0.0
        recorded_s += span
        print(f"{track_file_name(path)}: {table.frames} frames, {len(table)} pair-frames, {span:.0f} s recorded, "
              f"predicted in {dt:.2f} s ({span / dt if dt > 0 else float('inf'):.0f}x real time)", file=sys.stderr)
        tables.append(table)
    if executor is not None:
        executor.shutdown()
    n = write_predictions_csv(tables, args.out, args.ego_id)
    if args.trajectories:
        from cpt_predictor.formats.modes import forecast_paths
        from cpt_predictor.online.offline import write_trajectories_csv

        t_modes = time.perf_counter()
        positions = {(i, t): (x, y) for i, t, x, y in zip(tracks.track_id.astype(str).tolist(),
                                                            tracks.timestamp_ms.tolist(), tracks.x.tolist(),
                                                            tracks.y.tolist(), strict=True)}
        m = write_trajectories_csv(tables, args.trajectories, model, output,
                                   forecast_paths(scene.zones, scene.lanelet_map), positions)
        print(f"wrote {m} trajectory rows (two modes of {output.steps} steps of {output.step_s:g} s per pair-frame) "
              f"to {args.trajectories} in {time.perf_counter() - t_modes:.2f} s", file=sys.stderr)
    total = time.perf_counter() - t0
    print(f"wrote {n} rows to {args.out}; {recorded_s:.0f} s of traffic in {total:.2f} s "
          f"({recorded_s / total if total > 0 else float('inf'):.0f}x real time, reading included)")
    return 0


def _map_kind(args: argparse.Namespace) -> str:
    """The kind of scene of ``--map`` (or ``--paths``): which shipped model predicts it without ``--model``."""
    if args.paths:
        from cpt_predictor.scene.scene import Scene

        return Scene.from_yaml(args.paths, map_path=args.map).kind
    from cpt_predictor.scene.junction_zones import map_kind
    from cpt_predictor.scene.map_loading import load_lanelet_map

    return map_kind(load_lanelet_map(args.map))


def run_many(args: argparse.Namespace) -> int:
    """One task per track file on the trainer's executor, one CSV each in ``--out``; 1 if any file failed."""
    from tqdm import tqdm

    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.online.fleet import FileOutcome, FleetJob, output_paths, predict_files
    from cpt_predictor.online.predictor import PredictorConfig

    output_paths(args.out, args.tracks)  # two inputs of the same name: refused before any work
    model = load_model(args.model or default_model_path(_map_kind(args)))
    config = PredictorConfig(max_target_dist_m=args.max_target_dist, max_interacting_dist_m=args.max_interacting_dist)
    job = FleetJob(map_path=str(args.map), model=model, config=config, paths=args.paths, ego_id=args.ego_id)
    executor = None  # --workers 1: every file in this process, in order
    if args.workers != 1 or args.scheduler:
        from cpt_predictor.executors import make_executor

        executor = make_executor(args.workers, args.scheduler)
    t0 = time.perf_counter()
    bar = tqdm(total=len(args.tracks), desc="predict", unit="file", file=sys.stderr, disable=args.no_progress)

    def report(o: FileOutcome) -> None:
        r = o.result
        if o.status == "failed":
            line = f"{r.track_path}: error: {o.message}"
        else:
            rate = r.recorded_s / r.seconds if r.seconds > 0 else float("inf")
            line = (f"{r.track_path}: {r.frames} frames, {r.pair_frames} pair-frames, {r.recorded_s:.0f} s recorded, "
                    f"predicted in {r.seconds:.2f} s ({rate:.0f}x real time) -> {o.out_path}"
                    + (" (unchanged)" if o.status == "unchanged" else ""))
        bar.write(line, file=sys.stderr)
        bar.update(1)

    try:
        outcomes = predict_files(job, args.tracks, args.out, executor, force=args.force, on_outcome=report)
    finally:
        bar.close()
        if executor is not None:
            executor.shutdown()
    total = time.perf_counter() - t0
    ok = [o for o in outcomes if o.status != "failed"]
    failed = [o for o in outcomes if o.status == "failed"]
    recorded_s = sum(o.result.recorded_s for o in ok)
    print(f"wrote {sum(o.status == 'written' for o in ok)} files ({sum(o.result.rows for o in ok)} rows; "
          f"{sum(o.status == 'unchanged' for o in ok)} unchanged) to {args.out}; {recorded_s:.0f} s of traffic in "
          f"{total:.2f} s ({recorded_s / total if total > 0 else float('inf'):.0f}x real time, reading included)")
    if failed:
        print(f"{len(failed)} of {len(outcomes)} files failed: " + ", ".join(o.result.track_path for o in failed),
              file=sys.stderr)
        return 1
    return 0

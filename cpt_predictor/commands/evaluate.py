"""``cpt-predictor evaluate``: compare the models on recorded data under every protocol and write a report.

Frames come from a map and track files (``--map`` / ``--tracks``: conflict zones from the map,
interaction cases per file, 1 s windows) or from a frames file saved earlier (``--frames``, see
``--save-frames``).  The optional cross-scenario test trains on the main set and tests on
``--cross-map`` / ``--cross-tracks`` (or ``--cross-frames``).  Writes ``report.md``,
``results.csv`` and PNG plots into ``--out``.

``--trajectories`` also evaluates the predicted trajectories (the pair's two modes, with ``--model``'s
decision probabilities) against what each target really did (:mod:`cpt_predictor.evaluation.trajectories`):
``trajectories.md`` / ``trajectories.csv`` in ``--out``, the tables appended to the report.  The mode
drivers are cross-validated by recording file (``--mode-folds``, fitted inside the folds; 0: the model
file's own mode parameters, for recordings they were not fitted on).  It needs the recordings (``--map``
/ ``--tracks``: the targets' futures come from their tracks); ``--only-trajectories`` skips the protocols.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any


class EvaluateError(ValueError):
    """Bad arguments or inputs of ``evaluate``."""

    user_facing = True


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``evaluate``."""
    src = parser.add_argument_group("data")
    src.add_argument("--map", help="Lanelet2 map (.osm) of the recordings")
    src.add_argument("--tracks", nargs="+", metavar="FILE", help="INTERACTION vehicle track files (.csv)")
    src.add_argument("--frames", metavar="NPZ", help="frames file written by --save-frames (instead of --map/--tracks)")
    src.add_argument("--cross-map", help="map of the cross-scenario test set")
    src.add_argument("--cross-tracks", nargs="+", metavar="FILE", help="track files of the cross-scenario test set")
    src.add_argument("--cross-frames", metavar="NPZ", help="frames file of the cross-scenario test set")
    src.add_argument("--save-frames", metavar="NPZ", help="also save the extracted main frames here (not into git)")
    src.add_argument("--save-cross-frames", metavar="NPZ", help="also save the extracted cross-scenario frames here")
    ev = parser.add_argument_group("evaluation")
    ev.add_argument("--models", help="comma-separated models (default: every model available here); "
                    "known: ttc, logistic, lstm, cpt, eut_interactive, ablation_*, eut, cpt_rank, cpt_eq12, cpt_full")
    ev.add_argument("--folds", type=int, default=5, help="k of experiment 1, k-fold by pair (default 5)")
    ev.add_argument("--group-by", choices=("pair", "target"), default="pair",
                    help="what stays together in by-pair splits: the pair, or all pairs of a target vehicle")
    ev.add_argument("--seed", type=int, default=0, help="seed of every split and model (default 0)")
    ev.add_argument("--test-fraction", type=float, default=0.2,
                    help="held-out fraction in experiment 2 and the data-efficiency curve (default 0.2)")
    ev.add_argument("--shuffled-repeats", type=int, default=1, help="repeats of experiment 2 (default 1)")
    ev.add_argument("--curve-sizes", default="5,10,20,40,all",
                    help="training pairs of the data-efficiency curve, comma-separated, 'all' = every pool pair")
    ev.add_argument("--curve-repeats", type=int, default=3, help="seeded repeats of the curve (default 3; 0 = skip)")
    ev.add_argument("--curve-models", help="comma-separated models of the curve (default: all evaluated models)")
    ev.add_argument("--cpt-vs-eut", type=int, default=0, metavar="N",
                    help="also compare the interactive CPT with its EUT special case on the main set: likelihood-"
                    "ratio test and N bootstrap-by-target replicates of gamma and delta (0 = skip, the default)")
    ne = parser.add_argument_group("nested cross-validation by recording file (issue 17's protocol)")
    ne.add_argument("--nested-by-file", action="store_true",
                    help="the honest protocol: --folds folds of whole recording files (--map/--tracks), the whole "
                    "training (theta by IOC, the reaction time, the decision level, the route model) and the "
                    "logistic regressions fitted inside each fold; tables by time to the first passage, per pair at "
                    "1-4 s, and on the pairs the node publishes (report.md, frames.csv.gz, node_pairs.csv.gz)")
    ne.add_argument("--no-node-pairs", action="store_true", help="--nested-by-file without the node's pairs")
    ne.add_argument("--without", default="", metavar="MECHANISMS",
                    help="--nested-by-file: comma-separated mechanisms of the interactive model switched off (an "
                    "ablation): accel_belief, inertia, route")
    tr = parser.add_argument_group("predicted trajectories")
    tr.add_argument("--trajectories", action="store_true",
                    help="also evaluate the model's two modes (pass / yield trajectories) against the targets' "
                    "observed futures: ADE / FDE at 1, 2, 3, 5 s along the path and up to 15 s on the map, the "
                    "miss rate at 3 s (INTERACTION's rule), against constant velocity and acceleration (needs "
                    "--map/--tracks)")
    tr.add_argument("--only-trajectories", action="store_true",
                    help="only the trajectory evaluation (implies --trajectories; no protocols, no decision fits)")
    tr.add_argument("--model", help="parameter file of the trajectory evaluation (default: the shipped "
                    "config/cpt_params.yaml)")
    tr.add_argument("--mode-folds", type=int, default=5, metavar="K",
                    help="cross-validate the mode drivers over K folds of recording files, fitted inside the folds "
                    "(default 5; 0: the --model file's mode parameters as they are)")
    tr.add_argument("--workers", type=int, default=None,
                    help="local processes for the trajectory evaluation's utilities (default: all cores)")
    parser.add_argument("--out", required=True, help="output directory of the report")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise EvaluateError(f"empty model list {text!r}")
    return names


def parse_curve_sizes(text: str) -> tuple[int | None, ...]:
    """``"5,10,all"`` -> ``(5, 10, None)``; ``EvaluateError`` names a bad entry."""
    out: list[int | None] = []
    for item in (t.strip() for t in text.split(",")):
        if item == "all":
            out.append(None)
            continue
        try:
            n = int(item)
        except ValueError:
            raise EvaluateError(f"--curve-sizes: {item!r} is neither a number of pairs nor 'all'") from None
        if n < 1:
            raise EvaluateError(f"--curve-sizes: {n} must be >= 1")
        out.append(n)
    return tuple(out)


def frames_from_recordings(map_path: str, track_paths: list[str], progress: bool = True) -> Any:
    """FrameSet of every interaction case of the track files on the map's conflict zones."""
    from tqdm import tqdm

    from cpt_predictor.data import read_tracks
    from cpt_predictor.data.cases import extract_cases
    from cpt_predictor.data.frames import frames_from_cases

    try:
        from cpt_predictor.scene import Scene

        scene = Scene.from_map(map_path)
        cases = []
        for path in tqdm(track_paths, desc=f"cases {Path(map_path).stem}", unit="file", disable=not progress):
            cases.extend(extract_cases(scene, read_tracks(path), os.path.basename(path)))
    except ModuleNotFoundError as exc:
        if not (exc.name or "").startswith("cpt_predictor"):
            raise
        raise EvaluateError(f"frame extraction from recordings is not available in this build: {exc}") from exc
    if not cases:
        raise EvaluateError(f"no interaction cases found in {len(track_paths)} track file(s) on map {map_path}")
    return frames_from_cases(cases)


def _load(map_path: str | None, tracks: list[str] | None, frames: str | None, what: str, progress: bool) -> Any:
    if frames is not None:
        if map_path or tracks:
            raise EvaluateError(f"give either a frames file or a map with tracks for the {what} set, not both")
        from cpt_predictor.evaluation.frames_file import load_frames

        return load_frames(frames)
    if not map_path or not tracks:
        raise EvaluateError(f"the {what} set needs both a map and track files (or a frames file)")
    return frames_from_recordings(map_path, tracks, progress)


def _describe(frames: Any, by: str) -> str:
    import numpy as np

    from cpt_predictor.evaluation.pairs import n_groups

    files = sorted(set(np.asarray(frames.file).tolist()))
    return (f"{len(frames.label_pass)} frames, {n_groups(frames, 'pair')} pairs, {n_groups(frames, 'target')} targets, "
            f"pass {100 * float(np.mean(frames.label_pass)):.1f} %, {len(files)} file(s)"
            + (f" ({files[0]} .. {files[-1]})" if files else ""))


def _command_line() -> str:
    """The command line as typed when run as ``cpt-predictor`` (else just the subcommand name)."""
    if sys.argv and os.path.basename(sys.argv[0]) in ("cpt-predictor", "cli.py"):
        return "cpt-predictor " + shlex.join(sys.argv[1:])
    return "cpt-predictor evaluate (called from Python)"


def _data_name(map_path: str | None, frames: str | None) -> str:
    return Path(map_path).stem if map_path else Path(frames or "").stem


def run(args: argparse.Namespace) -> int:
    """Build the frames, run every protocol with a progress bar, write the report."""
    from tqdm import tqdm

    from cpt_predictor.evaluation.frames_file import save_frames
    from cpt_predictor.evaluation.models import MODEL_FACTORIES, ModelNotAvailableError, resolve_models
    from cpt_predictor.evaluation.pairs import n_groups
    from cpt_predictor.evaluation.protocols import EvaluationPlan, run_evaluation
    from cpt_predictor.evaluation.report import write_report

    progress = not args.no_progress
    if args.nested_by_file:
        return run_nested(args, progress)
    if args.only_trajectories or args.trajectories:
        if args.frames:
            raise EvaluateError("--trajectories needs the recordings (--map/--tracks), not a frames file: "
                                "the targets' futures come from their tracks")
        if not args.map or not args.tracks:
            raise EvaluateError("--trajectories needs --map and --tracks")
    if args.only_trajectories:
        _, lines = run_trajectories(args, progress)
        print("\n".join(lines))
        return 0
    names = _names(args.models)
    if names is None:
        names = []
        for name in MODEL_FACTORIES:
            try:
                resolve_models([name])
                names.append(name)
            except ModelNotAvailableError as exc:
                print(f"evaluate: skipping {name}: {exc}", file=sys.stderr)
    factories = resolve_models(names)
    curve_models = _names(args.curve_models)
    plan = EvaluationPlan(
        folds=args.folds,
        seed=args.seed,
        test_fraction=args.test_fraction,
        shuffled_repeats=args.shuffled_repeats,
        curve_sizes=parse_curve_sizes(args.curve_sizes),
        curve_repeats=args.curve_repeats,
        curve_models=tuple(curve_models) if curve_models is not None else None,
        group_by=args.group_by,
    )
    plan.curve_factories(factories)  # validates --curve-models before the data is read
    has_cross = bool(args.cross_map or args.cross_tracks or args.cross_frames)

    t0 = time.perf_counter()
    traj_frames = None
    if args.trajectories:
        from cpt_predictor.evaluation.observed_futures import frames_and_futures

        traj_frames = frames_and_futures(args.map, args.tracks, progress)
        frames = traj_frames.frames  # the same cases and frames as frames_from_recordings
    else:
        frames = _load(args.map, args.tracks, args.frames, "main", progress)
    if args.save_frames:
        save_frames(frames, args.save_frames)
    cross = None
    if has_cross:
        cross = _load(args.cross_map, args.cross_tracks, args.cross_frames, "cross-scenario", progress)
    if cross is not None and args.save_cross_frames:
        save_frames(cross, args.save_cross_frames)
    t_frames = time.perf_counter() - t0
    main_name = _data_name(args.map, args.frames)
    print(f"main set {main_name}: {_describe(frames, args.group_by)}")
    if cross is not None:
        cross_name = _data_name(args.cross_map, args.cross_frames)
        print(f"cross-scenario set {cross_name}: {_describe(cross, args.group_by)}")
        plan = dataclasses.replace(plan, cross_detail=f"{main_name} -> {cross_name}")

    total = plan.n_fits(n_groups(frames, plan.group_by), factories, cross is not None)
    t1 = time.perf_counter()
    with tqdm(total=total, desc="evaluate", unit="fit", disable=not progress) as bar:

        def on_fit(desc: str) -> None:
            bar.set_postfix_str(desc, refresh=False)
            bar.update(1)

        results = run_evaluation(frames, factories, plan, cross, on_fit)
    t_eval = time.perf_counter() - t1

    meta = {
        "command": _command_line(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "main set": f"{main_name}: {_describe(frames, args.group_by)}",
        "models": ", ".join(factories),
        "protocol settings": (f"{plan.folds}-fold by {plan.group_by}; shuffled frames {1 - plan.test_fraction:.0%}/"
                              f"{plan.test_fraction:.0%} x{plan.shuffled_repeats}; curve sizes {args.curve_sizes} "
                              f"x{plan.curve_repeats} repeats; seed {plan.seed}"),
        "time": f"frames {t_frames:.1f} s, {total} fits {t_eval:.1f} s",
    }
    if cross is not None:
        meta["cross-scenario set"] = f"{cross_name}: {_describe(cross, args.group_by)}"
    report = write_report(results, args.out, title="cpt_predictor evaluation", meta=meta)
    if args.cpt_vs_eut:
        from cpt_predictor.evaluation.cpt_vs_eut import cpt_vs_eut

        t2 = time.perf_counter()
        lines = cpt_vs_eut(frames, n_boot=args.cpt_vs_eut, seed=args.seed).lines()
        lines.append(f"(computed in {time.perf_counter() - t2:.0f} s)")
        with open(report, "a", encoding="utf-8") as f:
            f.write("\n" + "\n".join(lines) + "\n")
        print("\n".join(lines))
    if traj_frames is not None:
        _, lines = run_trajectories(args, progress, traj_frames)
        with open(report, "a", encoding="utf-8") as f:
            f.write("\n" + "\n".join(lines) + "\n")
        print("\n".join(lines))
    print(f"wrote {report} ({total} fits in {t_eval:.1f} s)")
    from cpt_predictor.evaluation.report import table1_lines

    print("\n".join(table1_lines(results)))
    return 0


def run_trajectories(args: argparse.Namespace, progress: bool, frames_tracks: Any = None) -> tuple[Any, list[str]]:
    """The trajectory evaluation of ``--model`` on the main recordings: writes trajectories.md / .csv.

    Returns the evaluation and the report section's lines (with the command and the time).
    """
    from cpt_predictor.evaluation.observed_futures import frames_and_futures
    from cpt_predictor.evaluation.trajectories import evaluate_model_trajectories
    from cpt_predictor.model.model_file import default_model_path, load_model

    model_path = args.model or default_model_path()
    model = load_model(model_path)
    if args.mode_folds == 1 or args.mode_folds < 0:
        raise EvaluateError(f"--mode-folds {args.mode_folds}: 0 (no fit) or at least 2 folds")
    t0 = time.perf_counter()
    data = frames_tracks if frames_tracks is not None else frames_and_futures(args.map, args.tracks, progress)
    frames = data.frames
    t1 = time.perf_counter()
    executor = None
    if args.workers != 1:
        from cpt_predictor.training import make_executor

        executor = make_executor(args.workers)
    try:
        ev = evaluate_model_trajectories(data, model, executor, folds=args.mode_folds)
    finally:
        if executor is not None:
            executor.shutdown()
    t2 = time.perf_counter()
    command = _command_line()
    if len(args.tracks) > 3:  # the shell's expansion of a file range, written back as a range
        first, last = Path(args.tracks[0]), Path(args.tracks[-1])
        command = command.replace(shlex.join(args.tracks), f"{first.parent}/{{{first.name} .. {last.name}}}")
    fit = (f"mode drivers cross-validated over {len(ev.fold_parameters)} folds of recording files (fitted inside "
           "the folds)" if ev.fold_parameters else "the model file's mode parameters")
    ev.notes = [f"Model {model_path} (p_pass), {fit}; data {_data_name(args.map, None)}: {_describe(frames, 'pair')}.",
                f"Command: `{command}` (frames {t1 - t0:.0f} s, fits, modes and errors {t2 - t1:.0f} s)."]
    ev.write(args.out)
    return ev, ev.lines()


def run_nested(args: argparse.Namespace, progress: bool) -> int:
    """``--nested-by-file``: the protocol of :mod:`cpt_predictor.evaluation.nested`, its report in ``--out``."""
    from dataclasses import replace

    from cpt_predictor.evaluation.nested import nested_cv, report_lines, write_results
    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.training import SHIPPED_MECHANISMS, make_executor

    if not args.map or not args.tracks:
        raise EvaluateError("--nested-by-file needs --map and --tracks (whole recordings: the folds are files)")
    mechanisms = SHIPPED_MECHANISMS
    for name in (n.strip() for n in args.without.split(",") if n.strip()):
        if name not in ("accel_belief", "inertia", "route"):
            raise EvaluateError(f"--without: {name!r} is not one of accel_belief, inertia, route")
        mechanisms = replace(mechanisms, **{name: False})
    base = load_model(args.model or default_model_path())
    bars: dict[str, Any] = {}

    def bar(step: str, done: int, total: int) -> None:
        if not progress:
            return
        from tqdm import tqdm

        b = bars.get(step) or bars.setdefault(step, tqdm(total=total, desc=step, unit="task", file=sys.stderr))
        b.update(done - b.n)
        if done >= total:
            b.close()

    executor = make_executor(args.workers)
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    try:
        results = nested_cv(args.map, args.tracks, base, k=args.folds, node_pairs=not args.no_node_pairs,
                            executor=executor, progress=bar, mechanisms=mechanisms)
    finally:
        executor.shutdown()
    end_load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    command = _command_line()
    if len(args.tracks) > 3:
        first, last = Path(args.tracks[0]), Path(args.tracks[-1])
        command = command.replace(shlex.join(args.tracks), f"{first.parent}/{{{first.name} .. {last.name}}}")
    meta = {"command": f"`{command}`", "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "mechanisms": ", ".join(f"{k}={v}" for k, v in dataclasses.asdict(mechanisms).items()),
            "load average (1 min) at start / end": f"{load[0]:.1f} / {end_load[0]:.1f} on {os.cpu_count()} cores"}
    report = write_results(results, args.out, meta)
    print("\n".join(report_lines(results, meta)))
    print(f"wrote {report}")
    return 0

"""fit-modes: fit the mode forecast's drivers to recordings and write them into a parameter file's ``modes`` section.

The pass driver is fitted on the frames whose target passed, the yield driver on those whose target yielded
(:mod:`cpt_predictor.forecast.fit`: T's arc length along its path over 3 s, least absolute deviations, from
:data:`~cpt_predictor.forecast.fit.FIT_START`).  Before
the final fit on every file, the fit is cross-validated over ``--folds`` folds of recording files (each fold's
drivers fitted without its files); the out-of-fold ADE / FDE at 3 s of each decision's mode on its own frames,
and constant acceleration's on the same frames, go into the section's provenance.  Everything else of
``--model`` is copied unchanged (the decision model is ``train``'s).
"""

from __future__ import annotations

import argparse
import sys
import time

PATH_OPTIONS = ("--map", "--tracks", "--out", "--model")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``fit-modes``."""
    parser.add_argument("--map", required=True, help="Lanelet2 map (.osm) of the recordings")
    parser.add_argument("--tracks", required=True, nargs="+", help="INTERACTION vehicle track files (.csv)")
    parser.add_argument("--model", help="parameter file to add the modes to (default: the shipped "
                        "config/cpt_params.yaml; its own modes, if any, are replaced)")
    parser.add_argument("--out", required=True, help="parameter file to write (may be --model itself)")
    parser.add_argument("--folds", type=int, default=5, help="folds of recording files of the cross-validation "
                        "(default 5; 0: skip it)")
    parser.add_argument("--horizon", type=float, default=3.0, help="fit horizon (s, default 3)")
    parser.add_argument("--workers", type=int, default=None, help="local processes for the folds' fits (default: "
                        "all cores; 1: this process)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Read the recordings, cross-validate, fit, write."""
    import dataclasses
    from datetime import date

    import numpy as np

    from cpt_predictor.evaluation.observed_futures import frame_futures, frames_and_futures
    from cpt_predictor.evaluation.trajectories import EVAL_STEP_S, constant_acceleration, mode_fit_data
    from cpt_predictor.forecast.fit import cross_validated_modes, fit_modes
    from cpt_predictor.model.mode_parameters import Provenance
    from cpt_predictor.model.model_file import default_model_path, load_model, save_model
    from cpt_predictor.model.portable_command import portable_command

    if args.folds == 1 or args.folds < 0:
        raise ValueError(f"--folds {args.folds}: 0 (no cross-validation) or at least 2")
    model = load_model(args.model or default_model_path())
    t0 = time.perf_counter()
    data = frames_and_futures(args.map, args.tracks, progress=not args.no_progress)
    dt = EVAL_STEP_S
    n = int(round(args.horizon / dt))
    fit_data = mode_fit_data(data.frames, frame_futures(data.frames, data.tracks, dt, n), dt)
    t1 = time.perf_counter()
    metrics: dict[str, float] = {"frames": float(len(fit_data)), "fit_horizon_s": float(args.horizon)}
    if args.folds >= 2:
        executor = None
        if args.workers != 1:
            from cpt_predictor.training import make_executor

            executor = make_executor(args.workers)
        try:
            s_pass, s_yield, _ = cross_validated_modes(fit_data, dt, n, folds=args.folds, horizon_s=args.horizon,
                                                       executor=executor)
        finally:
            if executor is not None:
                executor.shutdown()
        times = np.arange(1, n + 1) * dt
        ca = constant_acceleration(fit_data.s0, fit_data.v0, fit_data.a0, times)
        seen = np.isfinite(fit_data.future).all(axis=1)
        for name, own, pred in (("pass", fit_data.label_pass, s_pass), ("yield", ~fit_data.label_pass, s_yield)):
            rows = seen & own
            for label, p in ((f"cv_{name}_mode", pred), (f"cv_{name}_const_accel", ca)):
                err = np.abs(p[rows] - fit_data.future[rows])
                metrics[f"{label}_ade_{args.horizon:g}s"] = float(err.mean())
                metrics[f"{label}_fde_{args.horizon:g}s"] = float(err[:, -1].mean())
        metrics["cv_folds"] = float(args.folds)
    t2 = time.perf_counter()
    params, info = fit_modes(fit_data, args.horizon)
    metrics.update(info)
    t3 = time.perf_counter()
    metrics["fit_seconds"] = t3 - t0
    command = portable_command(sys.argv[1:], PATH_OPTIONS, [args.map, *args.tracks]) if sys.argv else ""
    files = sorted({str(f) for f in data.frames.file.tolist()})
    provenance = Provenance(
        data=f"{len(files)} track files ({files[0]} .. {files[-1]}) on {args.map.rsplit('/', 1)[-1]}; "
             f"{len(data.frames)} frames, {int(data.frames.label_pass.sum())} of them passing",
        date=date.today().isoformat(), command=command, metrics=metrics)
    save_model(dataclasses.replace(model, modes=dataclasses.replace(params, provenance=provenance)), args.out)
    print(f"wrote {args.out} (frames {t1 - t0:.0f} s, cross-validation {t2 - t1:.0f} s, fit {t3 - t2:.0f} s)")
    p, y = params.pass_driver, params.yield_driver
    print(f"  pass:  v0 {p.desired_speed:.2f} m/s, a {p.max_accel:.2f} m/s^2, tau {p.relax_time_s:.2f} s")
    print(f"  yield: v0 {y.desired_speed:.2f} m/s, a {y.max_accel:.2f} m/s^2, tau {y.relax_time_s:.2f} s, "
          f"T {y.time_headway_s:.2f} s, s0 {y.jam_gap_m:.2f} m, b {y.comfort_decel:.2f} m/s^2; obstacle at "
          f"{params.obstacle_s:+.2f} m (stops at {params.obstacle_s - y.jam_gap_m:+.2f} m), released "
          f"{params.release_headway_s:+.2f} s after I has cleared the zone")
    for k, v in metrics.items():
        if k.startswith("cv_") and k != "cv_folds":
            print(f"  {k} = {v:.3f}")
    return 0

"""train: fit the model on track files (theta by IOC, then the decision-level parameters) and write a parameter file."""

from __future__ import annotations

import argparse
import sys

#: The options whose values are paths (written portably in the provenance).
PATH_OPTIONS = ("--map", "--tracks", "--out", "--base", "--plots")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``train``."""
    parser.add_argument("--map", required=True, help="Lanelet2 map (.osm) of the recordings")
    parser.add_argument("--tracks", required=True, nargs="+", help="INTERACTION-format track files")
    parser.add_argument("--out", required=True, help="parameter file to write (YAML)")
    parser.add_argument("--base", help="parameter file with the starting values and the fixed settings "
                        "(feature scales, v_traffic, horizon; default: the shipped config/cpt_params.yaml)")
    parser.add_argument("--model", choices=["interactive", "paper"], default="interactive",
                        help="interactive (default): outcome trajectories a driver can picture (let the other go "
                        "first, commitment, zone sharing), a learned belief p_Iy, ASC and temperature; paper: "
                        "the paper's exact model (the options below apply to it)")
    parser.add_argument("--full", action="store_true", help="fit the full CPT (beta, lambda, delta, u0, "
                        "temperature too), not only the paper's alpha and gamma")
    parser.add_argument("--eut", action="store_true", help="fit nothing of the CPT: the expected-utility model")
    parser.add_argument("--weighting", choices=["rank_dependent", "paper_eq12"], help="weighting mode (default: "
                        "the base file's)")
    parser.add_argument("--keep-theta", action="store_true", help="keep the base file's utility weights (no IOC)")
    parser.add_argument("--max-lead-s", type=float, default=float("inf"),
                        help="fit the decision level on the frames at most this many seconds before the first "
                        "arrival only (default: all; the junction file: 6)")
    parser.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    parser.add_argument("--scheduler", help="Dask distributed scheduler address (optional extra 'distributed')")
    parser.add_argument("--plots", help="directory for the weighting- and value-function figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    """Train and write the parameter file, with provenance and (optionally) plots."""
    from dataclasses import replace
    from pathlib import Path

    from cpt_predictor.model.decision import CptParameters, Weighting
    from cpt_predictor.model.model_file import default_model_path, load_model, save_model
    from cpt_predictor.model.portable_command import portable_command
    from cpt_predictor.pair.cpt_fit import EUT_FREE, FULL_FREE, PAPER_FREE
    from cpt_predictor.training import train

    base = load_model(args.base or default_model_path())
    cpt = CptParameters(weighting=Weighting(args.weighting) if args.weighting else base.cpt.weighting)
    if args.eut:
        free = EUT_FREE
    elif args.full:
        free, cpt = FULL_FREE, replace(base.cpt, weighting=cpt.weighting)
    else:
        free = PAPER_FREE
    base = replace(base, cpt=cpt)
    bars: dict[str, object] = {}

    def progress(step: str, done: int, total: int) -> None:
        if args.no_progress:
            return
        from tqdm import tqdm

        bar = bars.get(step)
        if bar is None:
            bar = bars[step] = tqdm(total=total, desc=step, unit="task", file=sys.stderr)
        bar.update(done - bar.n)  # type: ignore[attr-defined]
        if done >= total:
            bar.close()  # type: ignore[attr-defined]

    # the provenance names the data relative to its data set, never a path of this machine
    command = portable_command(sys.argv[1:], PATH_OPTIONS, [args.map, *args.tracks]) if sys.argv else ""
    result = train(args.map, args.tracks, base, free=free, kind=args.model, learn_theta=not args.keep_theta,
                   workers=args.workers, scheduler=args.scheduler, command=command, progress=progress,
                   max_lead_s=args.max_lead_s)
    save_model(result.model, args.out)
    c, u = result.model.cpt, result.model.utility
    print(f"wrote {args.out}")
    print(f"  data: {len(result.data.cases)} cases, {len(result.data.frames)} frames, "
          f"{len(result.data.segments)} decision-free segments from {len(result.data.files)} files")
    if result.ioc is not None:
        print(f"  theta (IOC on {result.ioc.n_demos} segments, converged={result.ioc.converged}): "
              + ", ".join(f"{f}={t:+.4g}" for f, t in zip(u.features, u.theta, strict=True)))
    if result.proximity_losses:
        what = "reaction time s" if args.model == "interactive" else "proximity weight"
        print(f"  {what} (log loss on a subsample): "
              + ", ".join(f"{w:g}: {v:.4f}" for w, v in result.proximity_losses.items()))
    print(f"  cpt: alpha={c.alpha:.4f} gamma={c.gamma:.4f} beta={c.beta:.4f} lambda={c.lam:.4f} "
          f"delta={c.delta:.4f} u0={c.u0:.4g} T={c.temperature:.4g} ({c.weighting.value}); "
          f"loss={result.fit.loss:.4f}")
    if result.model.interaction is not None:
        i = result.model.interaction
        print(f"  interaction: wait={i.wait_weight:.4g}/s occupancy={i.occupancy_weight:.4g}/s asc_yield="
              f"{c.asc_yield:.4g} reaction_time={u.reaction_time_s:g}s; belief: intercept={i.belief_intercept:.3g} "
              f"gap={i.belief_gap:.3g}/s d_T={i.belief_d_target:.3g} v_T={i.belief_v_target:.3g} "
              f"d_I={i.belief_d_interacting:.3g} v_I={i.belief_v_interacting:.3g}")
    print("  train: " + ", ".join(f"{k}={v:.4g}" for k, v in result.metrics.items() if k.startswith("train_")))
    print("  seconds: " + ", ".join(f"{k}={v:.1f}" for k, v in result.seconds.items()))
    if args.plots:
        from cpt_predictor.model.plots import plot_value, plot_weighting

        out = Path(args.plots)
        out.mkdir(parents=True, exist_ok=True)
        plot_weighting(c, out / "weighting_function.png")
        plot_value(c, out / "value_function.png")
        print(f"  plots: {out / 'weighting_function.png'}, {out / 'value_function.png'}")
    return 0

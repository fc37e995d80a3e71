"""``cpt-predictor simulate``: write a synthetic scenario (map, INTERACTION-format tracks, ground-truth decisions).

Writes ``DIR/map.osm`` (Lanelet2, UTM projector with origin (0, 0) like the INTERACTION maps),
``DIR/vehicle_tracks_000.csv`` and ``DIR/decisions.csv`` (one row per target/interacting pair:
who, where, when, sampled or forced, the decision and Pr(pass) at the decision moment), then
prints a summary.
"""

from __future__ import annotations

import argparse
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``simulate``."""
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    parser.add_argument("--kind", choices=("roundabout", "merge"), default="roundabout", help="the map")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0); a seed fixes the files")
    parser.add_argument("--duration", type=float, default=300.0, metavar="SECONDS", help="length (default 300 s)")
    parser.add_argument(
        "--model",
        metavar="PARAMS.yaml",
        help="CPT parameter file whose model the drivers sample from (default: the shipped config/cpt_params.yaml)",
    )
    parser.add_argument(
        "--decision",
        choices=("cpt", "ttc"),
        default="cpt",
        help="decision model: cpt (the parameter file, via cpt_predictor.pair.pair_model; default) or ttc "
        "(the TTC rule)",
    )
    parser.add_argument(
        "--rate", type=float, default=None, metavar="VEH_PER_S", help="arrival rate per entry/ramp (default 0.07)"
    )
    parser.add_argument(
        "--priority-rate",
        type=float,
        default=None,
        metavar="VEH_PER_S",
        help="merge map: arrival rate on the main road (default twice --rate)",
    )
    parser.add_argument("--max-vehicles", type=int, default=None, help="stop spawning after this many vehicles")
    parser.add_argument("--speed", type=float, default=None, metavar="M_PER_S", help="mean desired speed (default 8.5)")


def run(args: argparse.Namespace) -> int:
    """Simulate, write the three files, print the summary."""
    from cpt_predictor.simulate.drivers import model_prob_pass, ttc_rule_prob_pass_window
    from cpt_predictor.simulate.scenario import ScenarioConfig, simulate_scenario, write_scenario

    overrides = {}
    if args.rate is not None:
        overrides["arrival_rate"] = args.rate
    if args.priority_rate is not None:
        overrides["priority_arrival_rate"] = args.priority_rate
    if args.speed is not None:
        overrides["speed_mean"] = args.speed
    config = ScenarioConfig(
        kind=args.kind, duration_s=args.duration, seed=args.seed, max_vehicles=args.max_vehicles, **overrides
    )
    if args.decision == "ttc":
        if args.model:
            raise ValueError("--model is only used with --decision cpt")
        prob_pass, name = ttc_rule_prob_pass_window, "TTC rule (eq. TTC_model)"
    else:
        from cpt_predictor.model.model_file import default_model_path, load_model

        path = args.model or default_model_path()
        prob_pass, name = model_prob_pass(load_model(path)), f"CPT model from {path}"

    t0 = time.perf_counter()
    result = simulate_scenario(config, prob_pass=prob_pass, decision_model=name)
    files = write_scenario(result, args.out)
    elapsed = time.perf_counter() - t0

    s = result.summary()
    print(f"simulated {config.duration_s:g} s of a {config.kind} (seed {config.seed}) in {elapsed:.1f} s")
    print(f"  decision model: {name}")
    print(f"  vehicles: {s['vehicles']}  ({s['decision_free_vehicles']} decision-free)  rows: {s['rows']}")
    print(
        f"  pairs: {s['pairs']}  sampled: {s['sampled']} (pass {s['sampled_pass']}, yield {s['sampled_yield']})  "
        f"forced: {s['forced']} (pass {s['forced_pass']}, yield {s['forced_yield']})"
    )
    for key, path in files.items():
        print(f"  {key}: {path}")
    return 0

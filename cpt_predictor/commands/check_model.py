"""``cpt-predictor check-model``: validate a parameter file and print what it holds."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``check-model``."""
    parser.add_argument("model", nargs="?", help="parameter file (default: the shipped config/cpt_params.yaml)")


def run(args: argparse.Namespace) -> int:
    """Load the file (raising a ModelFileError that names the bad key) and print a summary."""
    from cpt_predictor.model.model_file import default_model_path, load_model, model_to_dict

    path = args.model or default_model_path()
    model = load_model(path)
    doc = model_to_dict(model)
    print(f"{path}: valid ({doc['schema']} v{doc['version']})")
    c = doc["cpt"]
    print("  cpt: " + ", ".join(f"{k}={v}" for k, v in c.items()))
    u = doc["utility"]
    for name, th, sc in zip(u["features"], u["theta"], u["scales"], strict=True):
        print(f"  utility feature {name:<13} theta={th:+.4g}  scale={sc:.4g}")
    print(f"  v_traffic={u['v_traffic']} m/s  horizon={u['horizon']}  dt={u['dt']} s  decel_max={u['decel_max']} m/s^2")
    if "modes" in doc:
        m = doc["modes"]
        print("  modes: pass " + ", ".join(f"{k}={v:.4g}" for k, v in m["pass"].items()))
        print("         yield " + ", ".join(f"{k}={v:.4g}" for k, v in m["yield"].items())
              + f", obstacle_s={m['obstacle_s']:.4g}, release_headway_s={m['release_headway_s']:.4g}")
    else:
        print("  modes: none in the file (the FT fit, model.mode_parameters.DEFAULT_MODES)")
    pv = doc["provenance"]
    print(f"  provenance: {pv['date']} | {pv['command']} | {pv['data']}")
    for k, v in pv["metrics"].items():
        print(f"    {k} = {v}")
    return 0

"""Benchmark: time per pair-frame of the utilities (the paper's ``pair_utilities`` and the interactive
model's ``pair_outcomes``), not a test.

Prints the machine (nproc, CPU model, load) and, for batches of 1, 10 and 100 pair-frames, the
median (p50) and 99th percentile (p99) of the wall time of one call divided by the batch size, and
the p50 of the CPU time of the calling thread (what the wall time would be without other processes
competing for the cores: the wall time includes the time the process waits to be scheduled).
Pair-frames are random but realistic (target 1-40 m before the conflict point at 0-12 m/s, the
interacting vehicle within 40 m at 0-12 m/s, a stop line on half of them).

    .venv/bin/python bench/bench_utilities.py [--model config/cpt_params.yaml] [--calls 400]

The model's own utilities are measured (``utility.outcomes``: the shipped file is interactive), then the
paper preset's (``config/cpt_params_paper.yaml``) for comparison.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from machine import _cpu_model  # bench/machine.py, beside this script

from cpt_predictor.model.model_file import UtilityModel, default_model_path, load_model, paper_model_path
from cpt_predictor.utility import pair_utilities
from cpt_predictor.utility.outcomes import pair_outcomes


def _pairs(rng: np.random.Generator, B: int, dt: float) -> tuple[np.ndarray, ...]:
    s0, v0, a0 = rng.uniform(-40, -1, B), rng.uniform(0, 12, B), rng.uniform(-2, 2, B)
    hist = np.stack([s0 - 2 * v0 * dt + a0 * dt**2, s0 - v0 * dt, s0], axis=1)
    line = np.where(rng.random(B) < 0.5, np.nan, rng.uniform(-8, -3, B))
    return hist, rng.uniform(-40, 5, B), rng.uniform(0, 12, B), line


def main() -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=None, help="parameter file (default: the shipped one)")
    parser.add_argument("--calls", type=int, default=400, help="calls for batch size 1 (fewer for larger batches)")
    args = parser.parse_args()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    loads = " ".join(f"{v:.2f}" for v in load)
    print(f"machine: nproc={os.cpu_count()}  cpu={_cpu_model()}  load average={loads}")
    for path in (args.model or default_model_path(), paper_model_path()):
        _table(load_model(path).utility, args.calls)
    return 0


def _table(model: UtilityModel, n_calls: int) -> None:
    """The timing table of one utility model."""
    solve = pair_outcomes if model.outcomes == "interactive" else pair_utilities
    print(f"model: outcomes={model.outcomes} features={list(model.features)} theta={list(model.theta)} "
          f"N={model.horizon} dt={model.dt}")
    rng = np.random.default_rng(0)
    solve(*_pairs(rng, 4, model.dt), model)  # build the cached solver structure
    print(f"{'batch':>6} {'calls':>6} {'p50 ms/pair':>12} {'p99 ms/pair':>12} {'cpu p50':>9} {'converged':>10}")
    for B in (1, 10, 100):
        calls = max(10, n_calls // B)
        cases = [_pairs(rng, B, model.dt) for _ in range(calls)]
        times, cpu, ok = [], [], 0
        for case in cases:
            t0, c0 = time.perf_counter(), time.thread_time()
            res = solve(*case, model)
            times.append((time.perf_counter() - t0) / B)
            cpu.append((time.thread_time() - c0) / B)
            ok += int(res.converged.sum())
        ms, cpu_ms = np.asarray(times) * 1e3, np.asarray(cpu) * 1e3
        print(
            f"{B:>6} {calls:>6} {np.percentile(ms, 50):>12.3f} {np.percentile(ms, 99):>12.3f} "
            f"{np.percentile(cpu_ms, 50):>9.3f} {ok / (calls * B):>10.1%}"
        )


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark: the node's per-frame computation without ROS, and this machine's wake-up jitter.

The node's p99 latency on the 2-core VM is dominated by stalls that are not the node's: the same
fixed work takes 5-20x longer on some wake-ups after an idle gap.  This separates the two:

* frame compute: the node's own work per frame (``Predictor.step`` + ``StreamPredictor.predict``: the
  warm-started utilities and the decision, what ``cpt_predictor_node`` computes per frame before its
  outputs) on the latency benchmark's object streams (``--per-path``: objects per reference path, 6 fills
  every path: dense traffic), run back to back and at the node's 10 Hz cadence (sleeping between frames, as
  the node waits for input); also the Newton iterations per pair-frame;
* machine jitter: fixed workloads that do not change from call to call (a 5 ms compiled busy loop,
  a sum over a 1 MB array) timed back to back and after 95 ms of sleep.

    .venv/bin/python bench/bench_frame_compute.py [--objects 10 50 200] [--frames 300] [--per-path 2]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_node_latency import PER_PATH, object_frames
from machine import machine_line

GAP_S = 0.095


def _stats(ms: np.ndarray) -> str:
    return f"{np.percentile(ms, 50):7.2f} {np.percentile(ms, 99):7.2f} {ms.max():7.2f}"


def frame_times(scene, model, n_objects: int, frames: int, gap: float, per_path: int = PER_PATH
                ) -> tuple[np.ndarray, np.ndarray, object]:
    """(ms per frame of the node's computation (core step + predictions), pairs per frame, the solver's counts)."""
    from cpt_predictor.online.predictor import ObjectState, PredictorConfig
    from cpt_predictor.online.scene_predictor import predictor_for_zones
    from cpt_predictor.online.warm_starts import StreamPredictor

    predictor = predictor_for_zones(scene.zones, PredictorConfig())
    stream = StreamPredictor()
    out, pairs = [], []
    for f, rows in enumerate(object_frames(scene, n_objects, frames, per_path)):
        t_ms = 10_000 + 100 * f
        states = [ObjectState(str(oid), t_ms, x, y, psi, math.hypot(vx, vy)) for oid, x, y, psi, vx, vy in rows]
        t0 = time.perf_counter()
        res = predictor.step(t_ms, states)
        stream.predict(t_ms, res.keys, res.windows, model)
        out.append(time.perf_counter() - t0)
        pairs.append(len(res.keys))
        if gap:
            time.sleep(gap)
    return np.array(out[10:]) * 1e3, np.array(pairs[10:]), stream.memory.stats  # the first second fills the windows


def jitter_times(work, repeats: int, gap: float) -> np.ndarray:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        work()
        out.append(time.perf_counter() - t0)
        if gap:
            time.sleep(gap)
    return np.array(out) * 1e3


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, nargs="+", default=[10, 50, 200])
    ap.add_argument("--frames", type=int, default=300, help="frames per run (10 Hz)")
    ap.add_argument("--per-path", type=int, default=PER_PATH, help=f"objects per reference path (default {PER_PATH}; "
                    "6 fills every path)")
    args = ap.parse_args(argv)

    import numba

    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.scene.scene import Scene
    from cpt_predictor.simulate.map_builder import write_map
    from cpt_predictor.simulate.scenario import build_map
    from cpt_predictor.utility.solver import warm_up

    print(f"machine: {machine_line()}")
    workdir = Path(tempfile.mkdtemp(prefix="cpt_bench_frames_"))
    write_map(build_map("roundabout"), workdir / "map.osm")
    scene = Scene.from_map(workdir / "map.osm")
    model = load_model(default_model_path())
    warm_up(model.utility)
    print(f"map: synthetic roundabout, {len(scene.zones)} conflict zones; the latency benchmark's object streams, up "
          f"to {args.per_path} objects per reference path; {args.frames} frames per run, the first 10 not counted\n")
    print("node computation per frame (ms), no ROS     back to back: p50 p99 max  | at 10 Hz: p50 p99 max  | "
          "pairs/frame mean (max) | Newton iterations per pair-frame, warm pair-frames")
    for n in args.objects:
        fast, pairs, stats = frame_times(scene, model, n, args.frames, 0.0, args.per_path)
        paced, _, _ = frame_times(scene, model, n, args.frames, GAP_S, args.per_path)
        print(f"  {n:4d} objects                               {_stats(fast)}  | {_stats(paced)}  | "
              f"{pairs.mean():6.1f} ({pairs.max():3d})        | {stats.iterations_per_pair_frame():5.2f}, "
              f"{stats.warm_pair_frames / max(stats.pair_frames, 1):.0%}")

    @numba.njit(cache=False)
    def spin(k: int) -> float:
        s = 0.0
        for i in range(k):
            s += (i % 7) * 0.5
        return s

    spin(10)
    t0 = time.perf_counter()
    spin(1_000_000)
    k = int(1_000_000 * 0.005 / (time.perf_counter() - t0))
    block = np.ones(131072)  # 1 MB
    print("\nmachine jitter: fixed work (ms)             back to back: p50 p99 max  | after 95 ms sleep: p50 p99 max")
    for name, work, reps in (("5 ms compiled loop", lambda: spin(k), 300), ("sum of a 1 MB array", block.sum, 300)):
        print(f"  {name:40s} {_stats(jitter_times(work, reps * 10, 0.0))}  | "
              f"{_stats(jitter_times(work, reps, GAP_S))}")
    print(f"\nmachine at the end: {machine_line()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: what the published modes cost the node per frame, next to the frame without them.

The node's frame = the core step + the predictions (``bench_frame_compute.py``'s) + the rows it publishes
(:func:`~cpt_predictor.formats.prediction_rows.prediction_rows`).  Three ways, on the latency benchmark's
object streams over the synthetic roundabout, back to back:

* ``no modes``: the rows without modes (``publish_modes`` false);
* ``utility outcomes (before)``: the rows with the utility's outcome trajectories as the modes, 3 s at
  0.1 s on the zones' merging paths (what the node published before issue 17's forecasts);
* ``forecast modes``: the rows with the forecasts the node publishes now
  (:func:`~cpt_predictor.formats.modes.forecast_modes`, the IDM roll-out, at ``--horizon`` / ``--step``,
  default 15 s at 0.5 s, on the forecast paths, with each target's lateral offset).

Per frame the wall time and the thread's CPU time (``time.thread_time``: on a loaded machine the wall time
is mostly other processes'; the CPU time is this work's).  Each way runs twice, interleaved.

    .venv/bin/python bench/bench_mode_rows.py [--objects 50] [--frames 300] [--horizon 15] [--step 0.5]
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

from bench_node_latency import object_frames
from machine import machine_line


def frame_costs(scene, model, n_objects: int, frames: int, way: str, output, paths) -> tuple[np.ndarray, ...]:
    """(wall ms, CPU ms, pairs) per frame of the core step, the predictions and the rows of ``way``."""
    from cpt_predictor.formats.modes import FrameModes, forecast_modes
    from cpt_predictor.formats.prediction_rows import RowOptions, prediction_rows
    from cpt_predictor.online.predictor import ObjectState, PredictorConfig
    from cpt_predictor.online.scene_predictor import predictor_for_zones
    from cpt_predictor.pair.pair_model import predict_windows

    zone_paths = {z.id: z.merging for z in scene.zones}
    mode_paths = {"no modes": None, "utility outcomes (before)": zone_paths, "forecast modes": paths}[way]
    options = RowOptions(mode_paths=mode_paths, mode_output=output)
    predictor = predictor_for_zones(scene.zones, PredictorConfig())
    wall, cpu, pairs = [], [], []
    for f, rows in enumerate(object_frames(scene, n_objects, frames)):
        t_ms = 10_000 + 100 * f
        states = [ObjectState(str(oid), t_ms, x, y, psi, math.hypot(vx, vy)) for oid, x, y, psi, vx, vy in rows]
        where = {s.object_id: (s.x, s.y) for s in states}
        t0, c0 = time.perf_counter(), time.thread_time()
        res = predictor.step(t_ms, states)
        if res.windows is not None:
            pred = predict_windows(res.windows, model)
            modes = None
            if way == "utility outcomes (before)":
                modes = FrameModes(pred.s_pass, pred.s_yield, float(model.utility.dt))
            elif way == "forecast modes":
                xy = np.array([where[k.target_id] for k in res.keys], dtype=float).reshape(-1, 2)
                modes = forecast_modes(res.windows, model, output, paths, [k.zone_id for k in res.keys], xy)
            prediction_rows(res.keys, pred, options, modes)
            pairs.append(len(res.keys))
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    return np.array(wall[10:]) * 1e3, np.array(cpu[10:]) * 1e3, np.array(pairs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=50)
    ap.add_argument("--frames", type=int, default=300, help="frames per run (10 Hz stream, back to back)")
    ap.add_argument("--horizon", type=float, default=15.0, help="the forecast modes' horizon (s)")
    ap.add_argument("--step", type=float, default=0.5, help="their step (s)")
    args = ap.parse_args(argv)

    from cpt_predictor.forecast.driver_model import warm_up as warm_up_modes
    from cpt_predictor.formats.modes import ModeOutput, forecast_paths
    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.scene.scene import Scene
    from cpt_predictor.simulate.map_builder import write_map
    from cpt_predictor.simulate.scenario import build_map
    from cpt_predictor.utility.solver import warm_up

    print(f"machine: {machine_line()}")
    workdir = Path(tempfile.mkdtemp(prefix="cpt_bench_modes_"))
    write_map(build_map("roundabout"), workdir / "map.osm")
    scene = Scene.from_map(workdir / "map.osm")
    model = load_model(default_model_path())
    warm_up(model.utility)
    warm_up_modes()
    output = ModeOutput(args.horizon, args.step)
    paths = forecast_paths(scene.zones, scene.lanelet_map)
    print(f"{args.objects} objects, {args.frames} frames per run (the first 10 not counted); forecast modes "
          f"{output.horizon_s:g} s at {output.step_s:g} s\n")
    print("per frame (ms)                   CPU p50    p99 |  wall p50    p99     max | pairs mean (max)")
    for way in ("no modes", "utility outcomes (before)", "forecast modes") * 2:
        wall, cpu, pairs = frame_costs(scene, model, args.objects, args.frames, way, output, paths)
        print(f"  {way:28s} {np.percentile(cpu, 50):7.2f} {np.percentile(cpu, 99):6.2f} | "
              f"{np.percentile(wall, 50):8.2f} {np.percentile(wall, 99):6.2f} {wall.max():7.2f} | "
              f"{pairs.mean():.1f} ({pairs.max()})")
    print(f"\nmachine at the end: {machine_line()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

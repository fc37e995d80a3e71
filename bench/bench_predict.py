"""Benchmark: offline ``cpt-predictor predict`` rate as a multiple of real time (issue 20: >= 300x, 1000x in process).

    .venv/bin/python bench/bench_predict.py [--data-dir DIR] [--synthetic-seconds 300] [--json OUT] [--profile]

Two recordings:

* real: DR_USA_Roundabout_FT ``vehicle_tracks_000.csv`` with its map (skipped, with a message, when
  the data directory is absent; it defaults to ``$CPT_SHARED_DATA`` or ``<repo>/../shared/data``);
* synthetic: ``cpt-predictor simulate --duration 300`` (the synthetic roundabout, default traffic).

Each is run through the command itself (a subprocess, as a user runs it: its own printed rate,
reading and the map included, and its CPU time, worker processes included), with ``--workers 1``
(in-process) and ``--workers 2`` (the default on this 2-core machine), ``--repeat`` times each: the
whole process's wall time (interpreter start, imports, scene, replay, utilities, CSV) is the figure
(median, min, max).  Then the in-process computation alone (``predict_tracks``: the replay, the
warm-started utilities and the decision, after the scene, the tracks and the compiled kernels are
loaded), ``--repeat`` times in this process (the solver's batches split over every core, as ``predict --workers 1``
runs, and on one thread, alternating), and the solver's Newton iterations per problem and per
pair-frame, warm and, for comparison, every pair-frame cold.  ``--profile`` prints the top functions
of an in-process run (cProfile).  Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from machine import load_line, machine_info, machine_line  # noqa: E402

import cpt_predictor  # noqa: E402, F401 - before numpy: one BLAS thread per process (cpt_predictor/__init__.py)

CLI = [sys.executable, "-m", "cpt_predictor.cli"]
#: Issue 20's targets: ``predict`` of DR_USA_Roundabout_FT 000 as a whole process on 2 workers, and its computation
#: alone (``predict_tracks``), as multiples of real time.
TARGET_PROCESS_X = 300.0
TARGET_IN_PROCESS_X = 1000.0
_RATE = re.compile(r"wrote (\d+) rows .*; (\d+) s of traffic in ([0-9.]+) s")


def default_data_dir() -> Path:
    """``$CPT_SHARED_DATA`` or ``<repo>/../shared/data``."""
    env = os.environ.get("CPT_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def run_command(map_path: Path, tracks: Path, out_csv: Path, workers: int) -> dict:
    """``cpt-predictor predict --workers N`` as a subprocess: rows, recorded s, its wall time, rate and CPU time."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([*CLI, "predict", "--map", str(map_path), "--tracks", str(tracks), "--out", str(out_csv),
                           "--workers", str(workers)], capture_output=True, text=True, cwd=REPO, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"predict failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    m = _RATE.search(proc.stdout)
    if not m:
        raise SystemExit(f"unexpected predict output: {proc.stdout!r}")
    rows, recorded, seconds = int(m.group(1)), float(m.group(2)), float(m.group(3))
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"workers": workers, "rows": rows, "recorded_s": recorded, "seconds": seconds, "rate_x": recorded / seconds,
            "process_wall_s": wall, "process_cpu_s": cpu, "printed": proc.stdout.strip(),
            "per_file": proc.stderr.strip()}


def in_process(map_path: Path, tracks: Path, repeat: int) -> dict:
    """``predict_tracks`` alone, ``repeat`` times here (scene, tracks and kernels loaded first); iterations."""
    import numpy as np

    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.online.offline import predict_tracks, replayed_frames
    from cpt_predictor.online.scene_predictor import predictor_for_zones
    from cpt_predictor.online.warm_starts import SolverMemory, SolverStats
    from cpt_predictor.pair.pair_model import warm_up_prediction
    from cpt_predictor.scene.scene import Scene

    scene = Scene.from_map(map_path)
    model, table = load_model(default_model_path(scene.kind)), read_tracks(tracks)
    warm_up_prediction(model)
    threads = os.cpu_count() or 1  # as predict --workers 1 runs it (the solver's batches split over the cores)
    seconds, cpu, one_thread, stats = [], [], [], SolverStats()
    for i in range(repeat):  # alternating: the solver on every core, then on one thread
        t0, c0 = time.perf_counter(), time.process_time()
        predict_tracks(scene.zones, model, table, tracks.stem, stats=stats if i == 0 else None, threads=threads)
        seconds.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        t0 = time.perf_counter()
        predict_tracks(scene.zones, model, table, tracks.stem)
        one_thread.append(time.perf_counter() - t0)
    cold = SolverMemory()  # every pair-frame cold: the stream's previous frame never matches
    for _, keys, windows in replayed_frames(predictor_for_zones(scene.zones), scene.zones, table):
        if windows is not None:
            cold.inputs(keys, windows, model.utility, -1)
    recorded = float(table.timestamp_ms.max() - table.timestamp_ms.min()) / 1000.0

    def counts(st: SolverStats) -> dict:
        return {"pair_frames": st.pair_frames, "warm_pair_frames": st.warm_pair_frames,
                "problems": st.problems.tolist(), "warm_problems": st.warm.tolist(),
                "iterations": st.iterations.tolist(), "per_pair_frame": st.iterations_per_pair_frame(),
                "per_problem": st.iterations_per_problem()}

    return {"seconds": seconds, "median_s": float(np.median(seconds)), "rate_x": recorded / float(np.median(seconds)),
            "threads": threads, "cpu_s": cpu, "one_thread_seconds": one_thread,
            "one_thread_median_s": float(np.median(one_thread)),
            "one_thread_rate_x": recorded / float(np.median(one_thread)),
            "warm": counts(stats), "cold": counts(cold.stats)}


def run_in_process(map_path: Path, tracks: Path) -> None:
    """predict_tracks in this process (for the profile)."""
    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.online.offline import predict_tracks
    from cpt_predictor.scene.scene import Scene

    scene = Scene.from_map(map_path)
    predict_tracks(scene.zones, load_model(default_model_path(scene.kind)), read_tracks(tracks), tracks.stem)


def profile(map_path: Path, tracks: Path, top: int = 20) -> None:
    """cProfile of one in-process prediction: the top functions by internal time."""
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    run_in_process(map_path, tracks)
    prof.disable()
    print(f"\n--- profile of predict on {tracks.name} (internal time) ---")
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)


def main(argv: list[str] | None = None) -> int:
    import numpy as np

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=default_data_dir())
    ap.add_argument("--synthetic-seconds", type=float, default=300.0, help="0: no synthetic recording")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="--workers of the runs (default 1 2)")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs of each (default 5; the median is reported)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--profile", action="store_true", help="also print a cProfile of each in-process run")
    args = ap.parse_args(argv)

    info = machine_info()
    print(f"machine: {machine_line(info)}")
    work = Path(tempfile.mkdtemp(prefix="cpt_bench_predict_"))
    cases: dict[str, tuple[Path, Path] | None] = {}
    ft = args.data_dir / "interaction"
    ft_map = ft / "maps" / "DR_USA_Roundabout_FT.osm"
    ft_tracks = ft / "recorded_trackfiles" / "DR_USA_Roundabout_FT" / "vehicle_tracks_000.csv"
    if ft_map.is_file() and ft_tracks.is_file():
        cases["real: DR_USA_Roundabout_FT vehicle_tracks_000"] = (ft_map, ft_tracks)
    else:
        print(f"real recording skipped: {ft_tracks} or its map not found (set CPT_SHARED_DATA)")
        cases["real: DR_USA_Roundabout_FT vehicle_tracks_000"] = None
    if args.synthetic_seconds > 0:
        sim = work / "sim"
        subprocess.run([*CLI, "simulate", "--out", str(sim), "--duration", f"{args.synthetic_seconds:g}"], check=True,
                       capture_output=True, cwd=REPO)
        cases[f"synthetic: simulate --duration {args.synthetic_seconds:g}"] = (sim / "map.osm",
                                                                              sim / "vehicle_tracks_000.csv")
    results: dict[str, dict | None] = {}
    for name, paths in cases.items():
        if paths is None:
            results[name] = None
            continue
        map_path, tracks = paths
        runs = [[run_command(map_path, tracks, work / f"{tracks.stem}_{w}.csv", w) for _ in range(args.repeat)]
                for w in args.workers]
        inproc = in_process(map_path, tracks, args.repeat)
        results[name] = {"runs": [r[0] for r in runs], "repeats": runs, "in_process": inproc}
        print(f"\n{name}: {runs[0][0]['rows']} pair-frames, {runs[0][0]['recorded_s']:.0f} s recorded")
        for rs in runs:
            walls = np.array([r["process_wall_s"] for r in rs])
            rec, own = rs[0]["recorded_s"], np.median([r["seconds"] for r in rs])
            print(f"  cpt-predictor predict --workers {rs[0]['workers']}: whole process {np.median(walls):5.2f} s "
                  f"(median of {len(rs)}; min {walls.min():.2f}, max {walls.max():.2f}) -> "
                  f"{rec / np.median(walls):6.1f}x real time; its own printed time {own:.2f} s "
                  f"(after imports and the scene); CPU {np.median([r['process_cpu_s'] for r in rs]):.1f} s")
        w, c = inproc["warm"], inproc["cold"]
        print(f"  in-process computation (predict_tracks: replay, utilities, decision; the solver on "
              f"{inproc['threads']} threads, as predict --workers 1): {inproc['median_s']:.2f} s "
              f"(median of {len(inproc['seconds'])}; CPU {np.median(inproc['cpu_s']):.2f} s) -> "
              f"{inproc['rate_x']:.0f}x real time; on one thread {inproc['one_thread_median_s']:.2f} s -> "
              f"{inproc['one_thread_rate_x']:.0f}x")
        print(f"  Newton iterations per pair-frame {w['per_pair_frame']:.2f} warm ({w['warm_pair_frames']} of "
              f"{w['pair_frames']} pair-frames warm; per problem solved, identical ones once: "
              f"{w['per_problem']:.2f}), {c['per_pair_frame']:.2f} with every pair-frame cold")
        if args.profile:
            profile(map_path, tracks)
    end = load_line()
    print(f"\ntargets (issue 20): whole process --workers 2 >= {TARGET_PROCESS_X:g}x real time, in-process computation "
          f">= {TARGET_IN_PROCESS_X:g}x; {end}")
    for name, res in results.items():
        if res is None:
            continue
        two = [rs for rs in res["repeats"] if rs[0]["workers"] == 2]
        if two:
            x = two[0][0]["recorded_s"] / float(np.median([r["process_wall_s"] for r in two[0]]))
            print(f"  {name}: whole process --workers 2 {x:.0f}x: {'met' if x >= TARGET_PROCESS_X else 'missed'}")
        x = res["in_process"]["rate_x"]
        print(f"  {name}: in process {x:.0f}x: {'met' if x >= TARGET_IN_PROCESS_X else 'missed'}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"benchmark": "predict", "machine": info, "load_at_end": end,
                                         "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

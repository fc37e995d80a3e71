"""Benchmark: training time on DR_USA_Roundabout_FT 000-029 (target <= 10 min) and the 1 -> 2 worker speed-up.

    .venv/bin/python bench/bench_training.py [--data-dir DIR] [--files 30] [--speedup-files 10] [--json OUT]

1. The full ``cpt-predictor train`` on FT 000..(--files - 1) with its default workers (all cores): wall
   time, CPU time, and the seconds of each step that ``train`` prints (extract, ioc, proximity,
   utilities, cpt_fit, total).
2. The parallel part of training (extraction of the files + the utilities of every frame: the steps
   that run on the executor) with ``workers=1`` (in-process) and ``workers=2`` (a local process pool)
   on FT 000..(--speedup-files - 1), each in a fresh process (so no cache is shared); the speed-up
   and a check that both give the same frames and the same utilities bit for bit.  The machine
   is shared: before and after, a trivially parallel busy loop measures the speed-up that 2
   processes could get at that moment (2.0 on an idle 2-core machine).

The data directory defaults to ``$CPT_SHARED_DATA`` or ``<repo>/../shared/data``; without it the
benchmark says so and exits 0.  Not part of the test suite (about 5-10 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import hashlib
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

SCENARIO = "DR_USA_Roundabout_FT"
_SECONDS = re.compile(r"seconds: (.*)")


def default_data_dir() -> Path:
    """``$CPT_SHARED_DATA`` or ``<repo>/../shared/data``."""
    env = os.environ.get("CPT_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def ft_paths(data_dir: Path, n: int) -> tuple[Path, list[Path]]:
    """The FT map and track files 000..n-1 (SystemExit naming what is missing)."""
    root = data_dir / "interaction"
    osm = root / "maps" / f"{SCENARIO}.osm"
    tracks = [root / "recorded_trackfiles" / SCENARIO / f"vehicle_tracks_{i:03d}.csv" for i in range(n)]
    missing = [str(p) for p in [osm, *tracks] if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"missing data files: {missing[:3]}{' ...' if len(missing) > 3 else ''}")
    return osm, tracks


def full_train(osm: Path, tracks: list[Path], out: Path) -> dict:
    """``cpt-predictor train`` as a subprocess: its printed step seconds, wall and CPU time."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "cpt_predictor.cli", "train", "--map", str(osm), "--tracks",
                           *map(str, tracks), "--out", str(out), "--no-progress"], capture_output=True, text=True,
                          cwd=REPO, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"train failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    m = _SECONDS.search(proc.stdout)
    steps = {k: float(v) for k, v in (kv.split("=") for kv in m.group(1).split(", "))} if m else {}
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"files": len(tracks), "wall_s": wall, "cpu_s": cpu, "steps_s": steps, "printed": proc.stdout.strip()}


def parallel_part(osm: str, tracks: list[str], workers: int) -> dict:
    """Extraction + utilities of every frame on ``workers`` (the executor's share of ``train``)."""
    import numpy as np

    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.training import extract_training_data, frame_inputs, make_executor

    utility = load_model(default_model_path()).utility
    t0 = time.perf_counter()
    executor = make_executor(workers)
    try:
        data = extract_training_data(osm, tracks, executor=executor)
        t1 = time.perf_counter()
        inputs = frame_inputs(data.frames, utility, executor)
        t2 = time.perf_counter()
    finally:
        executor.shutdown()
    digest = hashlib.sha256()
    for a in (data.frames.s_T, data.frames.v_T, data.frames.s_I, inputs.u_pass_yield, inputs.u_pass_noyield,
              inputs.u_yield, inputs.p_interacting_yields):
        digest.update(np.ascontiguousarray(a).tobytes())
    return {"workers": workers, "files": len(tracks), "cases": len(data.cases), "frames": len(data.frames),
            "extract_s": t1 - t0, "utilities_s": t2 - t1, "total_s": t2 - t0, "sha256": digest.hexdigest()}


def _spin(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i % 7
    return total


def available_speedup(n: int = 6_000_000) -> float:
    """Speed-up of 2 processes over 1 on a trivially parallel busy loop: what the shared machine offers now."""
    from concurrent.futures import ProcessPoolExecutor

    t0 = time.perf_counter()
    _spin(n)
    _spin(n)
    one = time.perf_counter() - t0
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_spin, [1000, 1000]))  # started
        t0 = time.perf_counter()
        list(pool.map(_spin, [n, n]))
        two = time.perf_counter() - t0
    return one / two


def parallel_part_subprocess(osm: Path, tracks: list[Path], workers: int) -> dict:
    """:func:`parallel_part` in a fresh interpreter (no scene cache or warm imports shared between runs)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, __file__, "--part", str(workers), "--map", str(osm),
                           "--tracks", *map(str, tracks)], capture_output=True, text=True, cwd=REPO, check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"parallel part (workers={workers}) failed:\n{proc.stderr[-3000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=default_data_dir())
    ap.add_argument("--files", type=int, default=30, help="FT files of the full training run (default 30: 000-029)")
    ap.add_argument("--speedup-files", type=int, default=10, help="FT files of the 1-vs-2-worker runs (default 10)")
    ap.add_argument("--skip-full", action="store_true", help="only the speed-up runs")
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--part", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--map", help=argparse.SUPPRESS)
    ap.add_argument("--tracks", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.part:
        print(json.dumps(parallel_part(args.map, args.tracks, args.part)))
        return 0

    info = machine_info()
    print(f"machine: {machine_line(info)}")
    try:
        osm, tracks = ft_paths(args.data_dir, max(args.files, args.speedup_files))
    except FileNotFoundError as exc:
        print(f"training benchmark skipped: {exc} (set CPT_SHARED_DATA)")
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({"benchmark": "training", "machine": info, "skipped": str(exc)}))
        return 0
    result: dict = {"benchmark": "training", "machine": info}
    if not args.skip_full:
        out = Path(tempfile.mkdtemp(prefix="cpt_bench_train_")) / "trained.yaml"
        full = full_train(osm, tracks[: args.files], out)
        result["full"] = full
        steps = ", ".join(f"{k} {v:.1f} s" for k, v in full["steps_s"].items())
        print(f"\ncpt-predictor train on FT 000-{args.files - 1:03d} (default workers: {os.cpu_count()}): "
              f"{full['wall_s']:.1f} s wall ({full['wall_s'] / 60:.1f} min; target <= 10 min), "
              f"{full['cpu_s']:.1f} s CPU")
        print(f"  steps as train prints them: {steps}")
        print("  " + "\n  ".join(line for line in full["printed"].splitlines()[1:3]))
    sub = tracks[: args.speedup_files]
    calibration = available_speedup()
    runs = [parallel_part_subprocess(osm, sub, w) for w in (1, 2)]
    calibration = 0.5 * (calibration + available_speedup())
    one, two = runs
    result["speedup"] = {"runs": runs, "speedup_total": one["total_s"] / two["total_s"],
                         "speedup_extract": one["extract_s"] / two["extract_s"],
                         "speedup_utilities": one["utilities_s"] / two["utilities_s"],
                         "identical": one["sha256"] == two["sha256"] and one["frames"] == two["frames"],
                         "available_speedup": calibration}
    print(f"\nextraction + utilities on FT 000-{args.speedup_files - 1:03d} "
          f"({one['cases']} cases, {one['frames']} frames), each in a fresh process:")
    print("  workers  extract (s)  utilities (s)  total (s)  CPU (s)")
    for r in runs:
        print(f"  {r['workers']:7d}  {r['extract_s']:11.1f}  {r['utilities_s']:13.1f}  {r['total_s']:9.1f}  "
              f"{r['cpu_s']:7.1f}")
    s = result["speedup"]
    print(f"  speed-up 1 -> 2 workers: {s['speedup_total']:.2f}x (extract {s['speedup_extract']:.2f}x, utilities "
          f"{s['speedup_utilities']:.2f}x); same frames and utilities bit for bit: {s['identical']}")
    print(f"  what the shared machine offered meanwhile: 2 processes of a busy loop ran {calibration:.2f}x faster "
          f"than 1 (2.0 on an idle 2-core machine)")
    end = load_line()
    result["load_at_end"] = end
    print(f"\n{end} (the machine is shared: timings are noisy)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

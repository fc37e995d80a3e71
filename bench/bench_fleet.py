"""Benchmark: ``predict`` over many recordings (a task per file) on 1 and 2 local workers and a Dask cluster.

    .venv/bin/python bench/bench_fleet.py [--data-dir DIR] [--json OUT] [--repeat 1]
                                          [--set FT:DR_USA_Roundabout_FT:0-29] [--set GL:DR_USA_Intersection_GL:0-19]

Per set of track files (default: DR_USA_Roundabout_FT 000-029 and DR_USA_Intersection_GL 000-019, with
their maps; skipped with a message when the data directory is absent): the command as a user runs it
(a subprocess: interpreter, imports, scene, every file, the CSVs), ``--workers 1``, ``--workers 2`` and
``--scheduler`` on a local Dask cluster of 2 single-threaded worker processes (``distributed.LocalCluster``
started here, outside the timing); wall time, recorded seconds per second, speed-up over one worker, and
whether the three runs wrote the same bytes.  Not part of the test suite.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))

from machine import load_line, machine_info, machine_line  # noqa: E402

CLI = [sys.executable, "-m", "cpt_predictor.cli"]
DEFAULT_SETS = ("FT:DR_USA_Roundabout_FT:0-29", "GL:DR_USA_Intersection_GL:0-19")


def default_data_dir() -> Path:
    """``$CPT_SHARED_DATA`` or ``<repo>/../shared/data``."""
    env = os.environ.get("CPT_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def track_set(data: Path, spec: str) -> tuple[str, Path, list[Path]] | None:
    """(label, map, track files) of ``LABEL:SCENARIO:FIRST-LAST``, or None if any file is missing."""
    label, scenario, span = spec.split(":")
    first, last = (int(x) for x in span.split("-"))
    root = data / "interaction"
    map_path = root / "maps" / f"{scenario}.osm"
    tracks = [root / "recorded_trackfiles" / scenario / f"vehicle_tracks_{i:03d}.csv" for i in range(first, last + 1)]
    if not map_path.is_file() or not all(t.is_file() for t in tracks):
        return None
    return f"{label} {first:03d}-{last:03d}", map_path, tracks


def run(map_path: Path, tracks: list[Path], out: Path, extra: list[str]) -> dict:
    """One ``predict`` over ``tracks`` into the directory ``out``: wall time and its summary line."""
    t0 = time.perf_counter()
    proc = subprocess.run([*CLI, "predict", "--map", str(map_path), "--tracks", *map(str, tracks), "--out",
                           f"{out}/", "--no-progress", "--force", *extra], capture_output=True, text=True, cwd=REPO,
                          check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"predict {' '.join(extra)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return {"args": extra, "wall_s": wall, "summary": proc.stdout.strip().splitlines()[-1]}


def same_outputs(a: Path, b: Path) -> bool:
    """Every CSV of ``a`` is in ``b`` with the same bytes."""
    names = sorted(p.name for p in a.glob("*.csv"))
    return bool(names) and names == sorted(p.name for p in b.glob("*.csv")) and all(
        filecmp.cmp(a / n, b / n, shallow=False) for n in names)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=default_data_dir())
    ap.add_argument("--set", action="append", dest="sets", metavar="LABEL:SCENARIO:FIRST-LAST",
                    help=f"a set of track files (repeatable; default {' '.join(DEFAULT_SETS)})")
    ap.add_argument("--repeat", type=int, default=1, help="timed runs of each configuration (median reported)")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask cluster run")
    ap.add_argument("--local-workers", type=int, nargs="+", default=[1, 2],
                    help="--workers of the local runs (default 1 2; the speed-up is over the first)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)

    info = machine_info()
    print(f"machine: {machine_line(info)}")
    work = Path(tempfile.mkdtemp(prefix="cpt_bench_fleet_"))
    cluster = None
    if not args.no_dask:
        try:
            from distributed import LocalCluster

            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
            print(f"Dask: a local cluster of 2 single-threaded worker processes at {cluster.scheduler_address}")
        except ImportError:
            print("Dask run skipped: the optional extra 'distributed' is not installed")
    results = {}
    try:
        for spec in args.sets or DEFAULT_SETS:
            found = track_set(args.data_dir, spec)
            if found is None:
                print(f"{spec}: skipped (files not found under {args.data_dir})")
                continue
            label, map_path, tracks = found
            configs = {f"{w} worker{'s' if w > 1 else ''}": ["--workers", str(w)] for w in args.local_workers}
            if cluster is not None:
                configs["Dask, 2 workers"] = ["--scheduler", cluster.scheduler_address]
            rows = {}
            for name, extra in configs.items():
                out = work / f"{label.split()[0]}_{name.replace(' ', '_').replace(',', '')}"
                runs = [run(map_path, tracks, out, extra) for _ in range(args.repeat)]
                walls = sorted(r["wall_s"] for r in runs)
                rows[name] = {"wall_s": walls[len(walls) // 2], "walls": walls, "summary": runs[-1]["summary"],
                              "out": str(out)}
                print(f"  {label} {name}: {walls[len(walls) // 2]:.1f} s wall; {runs[-1]['summary']}", flush=True)
            first = next(iter(rows.values()))
            recorded = float(first["summary"].split(" s of traffic")[0].rsplit(";", 1)[-1])
            print(f"\n{label}: {len(tracks)} files, {recorded:.0f} s of traffic")
            for name, r in rows.items():
                same = same_outputs(Path(first["out"]), Path(r["out"]))
                r.update(rate_x=recorded / r["wall_s"], speedup=first["wall_s"] / r["wall_s"], same_as_1=same)
                print(f"  {name:16s} {r['wall_s']:7.1f} s wall (whole process) -> {r['rate_x']:6.0f}x real time, "
                      f"speed-up {r['speedup']:.2f}; outputs {'identical to' if same else 'DIFFER from'} "
                      f"{next(iter(rows))}'s")
            results[label] = {"files": len(tracks), "recorded_s": recorded, "runs": rows}
    finally:
        if cluster is not None:
            cluster.close()
    end = load_line()
    print(f"\n{end}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"benchmark": "fleet", "machine": info, "load_at_end": end,
                                         "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

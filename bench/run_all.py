"""Run every benchmark and write ``bench/results.md`` (summarised in docs/performance.md).

    .venv/bin/python bench/run_all.py                 # all, full length (about 35 minutes on 2 cores)
    .venv/bin/python bench/run_all.py --quick         # short versions (a few minutes), results to /tmp
    .venv/bin/python bench/run_all.py --only predict training
    .venv/bin/python bench/run_all.py --report-only   # rewrite results.md from the stored figures

Benchmarks (each a script of its own in ``bench/``, run as a subprocess; its output is shown and
its figures stored as ``<results>/<name>.json``, or ``.txt`` for those that print a table):
``predict`` (offline rate), ``training`` (FT 000-029 and the 1 -> 2 worker speed-up),
``node_memory`` (RSS over a 10-minute replay with 100 objects), ``node_latency`` (input in ->
prediction out through ROS per input style, with and without the ego, next to a trivial relay; the
node's CPU share; bytes per pair of each output), ``frame_compute`` (the node's computation
per frame without ROS, and the machine's wake-up jitter), ``fleet`` (``predict`` over FT 000-029 and GL
000-019 on 1 and 2 workers and a 2-worker Dask cluster), ``dense_latency`` and ``dense_frames`` (every
path full: 6 objects per reference path, 50 / 200 / 500 objects).  Not part of the test suite.  The machine is shared
with other work: every report carries its load average.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent
RESULTS = BENCH / "results"

#: name -> (script, full arguments, quick arguments); the JSON benchmarks get --json <results>/<name>.json
BENCHMARKS: dict[str, tuple[str, list[str], list[str]]] = {
    "predict": ("bench_predict.py", [], ["--synthetic-seconds", "120"]),
    "training": ("bench_training.py", [], ["--skip-full", "--speedup-files", "5"]),
    "node_memory": ("bench_node_memory.py", ["--minutes", "10"], ["--minutes", "1"]),
    "node_latency": ("bench_node_latency.py", ["--objects", "10", "50", "200", "--style", "odometry", "autoware",
                                               "autoware_predicted", "--ego"],
                     ["--seconds", "10", "--objects", "50", "--style", "odometry", "autoware", "autoware_predicted",
                      "--ego"]),
    "frame_compute": ("bench_frame_compute.py", ["--objects", "10", "50", "200", "500"],
                      ["--frames", "100", "--objects", "50"]),
    "fleet": ("bench_fleet.py", [], ["--set", "FT:DR_USA_Roundabout_FT:0-3", "--set", "GL:DR_USA_Intersection_GL:0-1"]),
    "dense_latency": ("bench_node_latency.py", ["--per-path", "6", "--objects", "50", "200", "500", "--style",
                                                "odometry", "autoware", "--ego"],
                      ["--per-path", "6", "--seconds", "10", "--objects", "50", "500", "--style", "odometry"]),
    "dense_frames": ("bench_frame_compute.py", ["--per-path", "6", "--objects", "50", "200", "500"],
                     ["--per-path", "6", "--frames", "100", "--objects", "50"]),
}
TEXT_OUTPUT = {"node_latency", "frame_compute", "dense_latency", "dense_frames"}  # print a table, no --json


def run_benchmark(name: str, results: Path, quick: bool) -> int:
    """Run one benchmark script, echoing its output; returns its exit code."""
    script, full, short = BENCHMARKS[name]
    path = BENCH / script
    if not path.is_file():
        print(f"\n=== {name}: {script} not found, skipped")
        return 0
    cmd = [sys.executable, str(path), *(short if quick else full)]
    if name not in TEXT_OUTPUT:
        cmd += ["--json", str(results / f"{name}.json")]
    print(f"\n=== {name}: {' '.join(cmd[1:])}", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO)
    lines = []
    for line in proc.stdout:
        print(line, end="", flush=True)
        lines.append(line)
    rc = proc.wait()
    if name in TEXT_OUTPUT and rc == 0:
        shown = " ".join(["python", f"bench/{script}", *cmd[2:]])
        (results / f"{name}.txt").write_text(f"$ {shown}\n" + "".join(lines))
    print(f"=== {name}: exit {rc} after {time.perf_counter() - t0:.0f} s", flush=True)
    return rc


def _load(results: Path, name: str) -> dict | None:
    p = results / f"{name}.json"
    return json.loads(p.read_text()) if p.is_file() else None


def _machine(m: dict) -> str:
    la = m["load_average"]
    return (f"{m['nproc']} CPUs ({m['cpu_model']}), {m['memory_gib']} GiB, load average {la[0]} / {la[1]} / "
            f"{la[2]} at the start; Python {m['python']}, numpy {m['numpy']}; commit {m['commit']}; {m['date']}"
            + ("; models " + ", ".join(f"{k} {v}" for k, v in m["models"].items()) if m.get("models") else ""))


def _ok(met: bool) -> str:
    return "met" if met else "**missed**"


def report(results: Path) -> str:
    """results.md from the stored figures."""
    out = ["# Benchmark results", "",
           "Written by `python bench/run_all.py` from the figures in `bench/results/`; each section names the",
           "machine and its load. The machine (2 cores) was shared with other jobs while these ran, so the",
           "timings are noisy (a loaded core slows a run by up to 2x); CPU seconds are given where they help.", ""]
    pr = _load(results, "predict")
    if pr:
        out += ["## Offline `predict` rate (targets: the whole process >= 300x real time, the computation alone "
                ">= 1000x)", "", f"Machine: {_machine(pr['machine'])}.", "",
                "| recording | pair-frames | recorded | `predict --workers` | whole process: median (min-max) | "
                "rate | printed time | CPU | target 300x |",
                "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
        for name, r in pr["results"].items():
            if r is None:
                out.append(f"| {name} | - | - | - | skipped: data not found | - | - | - | - |")
                continue
            for runs in r.get("repeats", [[c] for c in r["runs"]]):
                walls = sorted(c["process_wall_s"] for c in runs)
                med, c = walls[len(walls) // 2], runs[0]
                own = sorted(x["seconds"] for x in runs)[len(runs) // 2]
                cpu = sorted(x["process_cpu_s"] for x in runs)[len(runs) // 2]
                rate = c["recorded_s"] / med
                out.append(f"| {name} | {c['rows']} | {c['recorded_s']:.0f} s | {c['workers']} | {med:.2f} s "
                           f"({walls[0]:.2f}-{walls[-1]:.2f}, {len(runs)} runs) | **{rate:.0f}x** | {own:.2f} s | "
                           f"{cpu:.1f} s | {_ok(rate >= 300)} |")
        out += ["", "Whole process: the wall time of `cpt-predictor predict` as a subprocess, interpreter start, "
                "imports, map, reading, replay, utilities and CSV included; printed time: what the command itself "
                "prints (after its imports and the map); CPU: the process and its workers.", ""]
        rows = [(name, r["in_process"]) for name, r in pr["results"].items() if r and "in_process" in r]
        if rows:
            out += ["In-process computation alone (`predict_tracks`: replay, warm-started utilities, decision; the "
                    "scene, the tracks and the compiled kernels loaded before) and the solver's Newton iterations "
                    "(warm: as `predict` and the node run; cold: every pair-frame from its cold starts, the same "
                    "kernel):", "",
                    "| recording | computation: median | rate | target 1000x | on one thread | iterations per "
                    "pair-frame: warm / cold | per problem solved (warm) | warm pair-frames |",
                    "| --- | ---: | ---: | --- | ---: | ---: | ---: | ---: |"]
            for name, ip in rows:
                w, c = ip["warm"], ip["cold"]
                threads = f" ({ip['threads']} solver threads)" if "threads" in ip else ""
                one = (f"{ip['one_thread_median_s']:.2f} s = {ip['one_thread_rate_x']:.0f}x"
                       if "one_thread_median_s" in ip else "-")
                out.append(f"| {name} | {ip['median_s']:.2f} s{threads} | **{ip['rate_x']:.0f}x** | "
                           f"{_ok(ip['rate_x'] >= 1000)} | {one} "
                           f"| {w['per_pair_frame']:.2f} / {c['per_pair_frame']:.2f} | {w['per_problem']:.2f} | "
                           f"{w['warm_pair_frames']} of {w['pair_frames']} |")
            out.append("")
        out += ["At the end: " + pr.get("load_at_end", "") + ".", ""]
    fl = _load(results, "fleet")
    if fl:
        out += ["## `predict` over many recordings (`bench/bench_fleet.py`)", "",
                f"Machine: {_machine(fl['machine'])}.", "",
                "| files | recorded | executor | wall (whole process) | rate | speed-up over 1 worker | outputs |",
                "| --- | ---: | --- | ---: | ---: | ---: | --- |"]
        for label, r in fl["results"].items():
            alone = len(r["runs"]) == 1  # one configuration (e.g. GL 000-019 on 2 workers: the rate target)
            for name, x in r["runs"].items():
                target = " (target >= 100x: " + _ok(x["rate_x"] >= 100) + ")" if label.startswith("GL") else ""
                speedup = "-" if alone else f"{x['speedup']:.2f}"
                same = "-" if alone else ("identical to 1 worker" if x["same_as_1"] else "**differ**")
                out.append(f"| {label} ({r['files']} files) | {r['recorded_s']:.0f} s | {name} | {x['wall_s']:.1f} s | "
                           f"**{x['rate_x']:.0f}x**{target} | {speedup} | {same} |")
        out += ["", "Dask: a `distributed.LocalCluster` of 2 single-threaded worker processes on this machine, "
                "started before the timing (`predict --scheduler`). At the end: " + fl.get("load_at_end", "") + ".",
                ""]
    tr = _load(results, "training")
    if tr and "skipped" not in tr:
        out += ["## Training", "", f"Machine: {_machine(tr['machine'])}.", ""]
        if "full" in tr:
            f = tr["full"]
            steps = ", ".join(f"{k} {v:.1f} s" for k, v in f["steps_s"].items())
            out += [f"`cpt-predictor train` on DR_USA_Roundabout_FT 000-{f['files'] - 1:03d} (default workers: all "
                    f"cores): **{f['wall_s']:.0f} s = {f['wall_s'] / 60:.1f} min** wall, {f['cpu_s']:.0f} s CPU "
                    f"(target <= 10 min: {_ok(f['wall_s'] <= 600)}).", "", f"Steps as `train` prints them: {steps}.",
                    ""]
        s = tr["speedup"]
        one, two = s["runs"]
        out += [f"Speed-up from 1 to 2 local workers, on the parallel part of training (extraction of the files "
                f"and the utilities of every frame) for FT 000-{one['files'] - 1:03d} ({one['cases']} cases, "
                f"{one['frames']} frames), each run in a fresh process:", "",
                "| workers | extract | utilities | total | CPU |", "| ---: | ---: | ---: | ---: | ---: |"]
        for r in (one, two):
            out.append(f"| {r['workers']} | {r['extract_s']:.1f} s | {r['utilities_s']:.1f} s | {r['total_s']:.1f} s "
                       f"| {r['cpu_s']:.1f} s |")
        out += ["", f"Speed-up **{s['speedup_total']:.2f}x** (extract {s['speedup_extract']:.2f}x, utilities "
                f"{s['speedup_utilities']:.2f}x); the two runs give the same frames and utilities bit for bit: "
                f"{s['identical']}. Meanwhile a trivially parallel busy loop got "
                f"{s.get('available_speedup', float('nan')):.2f}x from 2 processes (2.0 on an idle 2-core machine; "
                f"less when other jobs hold a core): the bound on what this run could show. At the end: "
                f"{tr.get('load_at_end', '')}.", ""]
    elif tr:
        out += ["## Training", "", f"Skipped: {tr['skipped']}", ""]
    me = _load(results, "node_memory")
    if me:
        s, d, st = me["summary"], me["final_diagnostics"], me["stream"]
        w = s["window_s"]
        out += [f"## Node memory over a {me['minutes']:g}-minute replay (target: flat within 5 MB)", "",
                f"Machine: {_machine(me['machine'])}.", "",
                f"Stream: {st['frames']} frames at 10 Hz, {st['objects_per_frame_min']}-{st['objects_per_frame_max']} "
                f"objects per frame ({st['simulated_vehicles']} simulated vehicles passing through, "
                f"{st['simulated_per_frame_mean']:.0f} at a time on average, the rest background objects on no "
                f"path), replayed from a bag at recorded speed into `cpt_predictor_node`; VmRSS from `/proc` every "
                f"second.", "",
                "| ready | first window: mean / max | last window: mean / max | growth: means / maxima / after "
                "warm-up | node CPU | frames processed | target |",
                "| ---: | ---: | ---: | ---: | ---: | ---: | --- |",
                f"| {s['ready_mib']:.1f} MiB | {s['first_mean_mib']:.1f} / {s['first_max_mib']:.1f} MiB | "
                f"{s['last_mean_mib']:.1f} / {s['last_max_mib']:.1f} MiB | {s['growth_mib']:+.1f} / "
                f"**{s['growth_max_mib']:+.1f}** / **{s['growth_after_warmup_mib']:+.1f} MiB** | "
                f"{100 * s['cpu_share']:.0f} % of a core | {d.get('frames_processed')} of {st['frames']} | "
                f"{_ok(abs(s['growth_max_mib']) <= 5.0 and abs(s['growth_after_warmup_mib']) <= 5.0)} |", "",
                f"Mean RSS per {w:.0f} s window (MiB): {' '.join(f'{m:.1f}' for m in s['window_means_mib'])}.", "",
                f"The node loads the compiled solver (numba, LLVM: about 115 MiB of the ready size) before it is "
                f"ready; the first window still holds a one-time step (the first frames' buffers and pairs), so "
                f"its mean is lower than the rest; the growth is therefore given as the difference of the window "
                f"means, of "
                f"the window maxima, and of the last and the second window's means (after the warm-up). Node "
                f"diagnostics at the end: tracked objects {d.get('tracked_objects')}, pending frames "
                f"{d.get('pending_frames')}, cycle time p50 / p99 {float(d.get('cycle_time_p50_ms', 'nan')):.1f} / "
                f"{float(d.get('cycle_time_p99_ms', 'nan')):.1f} ms. "
                f"At the end: {me.get('load_at_end', '')}.", ""]
    for name, title in (("dense_latency", "Dense traffic: every path full, through ROS (`bench/bench_node_latency.py "
                                           "--per-path 6`)"),
                        ("dense_frames", "Dense traffic: the node's computation per frame without ROS "
                                          "(`bench/bench_frame_compute.py --per-path 6`)")):
        if (results / f"{name}.txt").is_file():
            out += [f"## {title}", "", "```", (results / f"{name}.txt").read_text().rstrip(), "```", ""]
    lat = results / "node_latency.txt"
    if lat.is_file():
        out += ["## Node latency (`bench/bench_node_latency.py`)", "", "```", lat.read_text().rstrip(), "```", ""]
    frames = results / "frame_compute.txt"
    if frames.is_file():
        out += ["## The node's computation per frame, and the machine's wake-up jitter "
                "(`bench/bench_frame_compute.py`)", "",
                "The same work as the node's frame (core step + predictions), without ROS, back to back and at "
                "10 Hz; and fixed workloads timed the same two ways. On this VM any work that follows an idle gap "
                "sometimes stalls for tens of milliseconds: that, not the node's computation, sets the node's p99.",
                "", "```", frames.read_text().rstrip(), "```", ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short versions (results to /tmp/cpt_bench_quick)")
    ap.add_argument("--only", nargs="+", choices=list(BENCHMARKS), help="run only these")
    ap.add_argument("--results", type=Path, help="figures directory (default bench/results)")
    ap.add_argument("--report-only", action="store_true", help="only rewrite results.md from the stored figures")
    args = ap.parse_args(argv)
    results = args.results or (Path("/tmp/cpt_bench_quick") if args.quick else RESULTS)
    results.mkdir(parents=True, exist_ok=True)
    failed = []
    if not args.report_only:
        for name in args.only or list(BENCHMARKS):
            if run_benchmark(name, results, args.quick) != 0:
                failed.append(name)
    md = results.parent / "results.md" if results == RESULTS else results / "results.md"
    md.write_text(report(results) + "\n")
    print(f"\nwrote {md}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

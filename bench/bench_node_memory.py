"""Benchmark: the node's resident memory over a replay at 10 Hz with 100 objects (target: flat within 5 MB).

    .venv/bin/python bench/bench_node_memory.py [--minutes 10] [--objects 100] [--json OUT] [--keep DIR]

The stream: ``cpt-predictor simulate`` (synthetic roundabout) at a high arrival rate (0.3 vehicles/s
per entry, which fills the ring: ~45 vehicles at once, arriving, interacting and leaving with new
ids), topped up in every frame to ``--objects`` with background objects (slow circles in the map's
corners, tracked but on no path; their number changes as the simulated traffic does, so they too
vanish and reappear).  It is written as an INTERACTION track file, converted with ``cpt-predictor
bag``, and played with ``cpt-predictor replay`` at recorded speed into ``cpt_predictor_node``
(default parameters, the simulated map), all on a ROS domain of its own (localhost only).

Every second the node's VmRSS is read from ``/proc/<pid>/status`` (and its CPU time from
``/proc/<pid>/stat``) and its ``/diagnostics`` are recorded.  Reported: RSS over the first and
the last minute of the replay (mean, max) and their difference; the node's CPU share; frames
processed against frames sent.  ``--minutes`` sets the duration (10 for the figures; 1-2 for a
quick check; the windows are then a third of the run).  Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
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

HZ = 10.0
ARRIVAL_RATE = 0.3
BACKGROUND_ID = 100_000
CLK_TCK = os.sysconf("SC_CLK_TCK")


def stream_tracks(out_dir: Path, seconds: float, objects: int, seed: int = 0) -> tuple[Path, Path, dict]:
    """The map and track file of the stream (see the module docstring) and its counts."""
    import numpy as np

    from cpt_predictor.data.tracks import TrackTable, write_tracks
    from cpt_predictor.scene.scene import Scene
    from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario

    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=seconds, seed=seed,
                                                            arrival_rate=ARRIVAL_RATE)), out_dir / "sim")
    sim = files["tracks"]
    from cpt_predictor.data.tracks import read_tracks

    t = read_tracks(sim)
    stamps, per_frame = np.unique(t.timestamp_ms, return_counts=True)
    frames = np.arange(stamps.min(), stamps.max() + 1, int(1000 / HZ))
    count = dict(zip(stamps.tolist(), per_frame.tolist(), strict=True))
    x0, y0, x1, y1 = Scene.from_map(files["map"]).bounds()
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    rng = np.random.default_rng(seed)
    n_bg = max(0, objects - int(per_frame.min()))
    corner = np.stack([np.where(np.arange(n_bg) % 2, x1, x0), np.where((np.arange(n_bg) // 2) % 2, y1, y0)], axis=1)
    centre = np.array([cx, cy]) + (corner - [cx, cy]) * rng.uniform(0.75, 0.95, (n_bg, 1))
    phase = rng.uniform(0, 2 * np.pi, n_bg)
    cols: dict[str, list] = {k: [] for k in ("track_id", "frame_id", "timestamp_ms", "x", "y", "vx", "vy", "psi")}
    for k, ts in enumerate(frames.tolist()):
        n = max(0, objects - count.get(ts, 0))
        j = np.arange(n)
        a = phase[:n] + 0.5 * (ts - frames[0]) / 1000.0  # 3 m circles at 1.5 m/s
        psi = a + np.pi / 2
        cols["track_id"].append(BACKGROUND_ID + j)
        cols["frame_id"].append(np.full(n, k + 1))
        cols["timestamp_ms"].append(np.full(n, ts))
        cols["x"].append(centre[:n, 0] + 3 * np.cos(a))
        cols["y"].append(centre[:n, 1] + 3 * np.sin(a))
        cols["vx"].append(1.5 * np.cos(psi))
        cols["vy"].append(1.5 * np.sin(psi))
        cols["psi"].append(psi)
    bg = {k: np.concatenate(v) for k, v in cols.items()}
    nb = len(bg["track_id"])
    table = TrackTable(
        track_id=np.r_[t.track_id, bg["track_id"]],
        frame_id=np.r_[t.frame_id, bg["frame_id"]],
        timestamp_ms=np.r_[t.timestamp_ms, bg["timestamp_ms"]],
        agent_type=np.r_[t.agent_type, np.full(nb, "car")],
        x=np.r_[t.x, bg["x"]], y=np.r_[t.y, bg["y"]], vx=np.r_[t.vx, bg["vx"]], vy=np.r_[t.vy, bg["vy"]],
        psi_rad=np.r_[t.psi_rad, bg["psi"]],
        length=np.r_[t.length, np.full(nb, 4.5)], width=np.r_[t.width, np.full(nb, 1.8)],
    )
    path = out_dir / "stream_tracks.csv"
    write_tracks(table, path)
    _, n_per = np.unique(table.timestamp_ms, return_counts=True)
    info = {"frames": len(frames), "rows": len(table), "objects_per_frame_min": int(n_per.min()),
            "objects_per_frame_max": int(n_per.max()), "simulated_vehicles": int(len(np.unique(t.track_id))),
            "simulated_per_frame_mean": float(per_frame.mean()), "background_ids": n_bg}
    return files["map"], path, info


def rss_kib(pid: int) -> int:
    """VmRSS of ``pid`` in KiB (/proc/<pid>/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


def cpu_s(pid: int) -> float:
    """utime + stime of ``pid`` in seconds (/proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def run(map_file: Path, bag: Path, seconds: float, work: Path) -> dict:
    """Node + replay; samples of (t, rss KiB, cpu s, diagnostics) every second of the replay."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from cpt_predictor.formats.topics import remap_arguments
    from cpt_predictor.ros.demo_session import follow_diagnostics, free_domain, stop_processes

    domain = free_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    logs = {k: open(work / f"{k}.log", "w") for k in ("node", "replay")}
    node = subprocess.Popen([sys.executable, "-m", "cpt_predictor.ros.node", "--ros-args", *remap_arguments(), "-p",
                             f"map_file:={map_file}"], stdout=logs["node"], stderr=subprocess.STDOUT, env=env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    samples: list[dict] = []
    replay = None
    try:
        me = rclpy.create_node("memory_bench", context=ctx)

        diag = follow_diagnostics(me)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(me)
        deadline = time.monotonic() + 60
        while not diag:
            if time.monotonic() > deadline or node.poll() is not None:
                raise RuntimeError(f"the node did not come up; see {work / 'node.log'}")
            ex.spin_once(timeout_sec=0.1)
        rss_ready = rss_kib(node.pid)
        replay = subprocess.Popen([sys.executable, "-m", "cpt_predictor.cli", "replay", str(bag),
                                   "--wait-subscribers", "30"], stdout=logs["replay"], stderr=subprocess.STDOUT,
                                  env=env)
        start = time.monotonic()
        cpu0 = cpu_s(node.pid)
        next_sample = start
        while replay.poll() is None:
            ex.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if now >= next_sample:
                next_sample += 1.0
                samples.append({"t": now - start, "rss_kib": rss_kib(node.pid), "cpu_s": cpu_s(node.pid) - cpu0,
                                **{k: diag.get(k) for k in ("frames_processed", "tracked_objects", "active_pairs",
                                                            "pending_frames", "cycle_time_p99_ms")}})
            if now - start > seconds + 120:
                raise RuntimeError("the replay did not end in time")
        end = time.monotonic() + 3.0  # the last frames and diagnostics
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        final = dict(diag)
        final_rss, final_cpu, wall = rss_kib(node.pid), cpu_s(node.pid) - cpu0, time.monotonic() - start
        me.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        stop_processes([p for p in (replay, node) if p is not None], grace_s=30.0)
        for f in logs.values():
            f.close()
    return {"domain": domain, "rss_ready_kib": rss_ready, "final_rss_kib": final_rss, "node_cpu_s": final_cpu,
            "wall_s": wall, "final_diagnostics": final, "samples": samples,
            "replay_log": (work / "replay.log").read_text()[-600:]}


def summarize(res: dict, seconds: float) -> dict:
    """RSS per window of the replay (a minute, or a third of a short run): the first, the last, all of them.

    The first window holds a one-time step: the first predictions load the utility solver's modules
    and caches.  So the growth is given three ways: last - first window means, last - first window
    maxima, and last - second window means (after the warm-up).
    """
    import numpy as np

    window = min(60.0, seconds / 3.0)
    t = np.array([s["t"] for s in res["samples"]])
    rss = np.array([s["rss_kib"] for s in res["samples"]]) / 1024.0
    play_end = float(t.max())
    edges = np.arange(0.0, play_end + 1e-9, window)
    windows = [rss[(t >= a) & (t < a + window)] for a in edges]
    windows = [w for w in windows if w.size]
    first, second = windows[0], windows[1] if len(windows) > 1 else windows[0]
    last = rss[t >= play_end - window]
    return {"window_s": window, "first_mean_mib": float(first.mean()), "first_max_mib": float(first.max()),
            "last_mean_mib": float(last.mean()), "last_max_mib": float(last.max()),
            "growth_mib": float(last.mean() - first.mean()), "growth_max_mib": float(last.max() - first.max()),
            "growth_after_warmup_mib": float(last.mean() - second.mean()), "max_mib": float(rss.max()),
            "window_means_mib": [round(float(w.mean()), 2) for w in windows],
            "ready_mib": res["rss_ready_kib"] / 1024.0,
            "cpu_share": res["node_cpu_s"] / res["wall_s"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="replay length (default 10)")
    ap.add_argument("--objects", type=int, default=100, help="objects per frame (default 100)")
    ap.add_argument("--json", type=Path, help="write the figures (and the per-second samples) here")
    ap.add_argument("--keep", type=Path, help="work directory to keep (default: a temporary one)")
    ap.add_argument("--resummarize", type=Path, help=argparse.SUPPRESS)  # recompute the summary of a stored run
    args = ap.parse_args(argv)
    if args.resummarize:
        stored = json.loads(args.resummarize.read_text())
        stored["summary"] = summarize(stored, stored["minutes"] * 60.0)
        args.resummarize.write_text(json.dumps(stored, indent=1))
        print(json.dumps(stored["summary"], indent=1))
        return 0
    info = machine_info()
    print(f"machine: {machine_line(info)}")
    work = args.keep or Path(tempfile.mkdtemp(prefix="cpt_bench_memory_"))
    work.mkdir(parents=True, exist_ok=True)
    seconds = args.minutes * 60.0
    t0 = time.perf_counter()
    map_file, tracks, stream = stream_tracks(work, seconds + 1.0, args.objects)
    bag = work / "stream_bag"
    subprocess.run([sys.executable, "-m", "cpt_predictor.cli", "bag", "--tracks", str(tracks), "--out", str(bag)],
                   check=True, capture_output=True, cwd=REPO)
    print(f"stream: {stream['frames']} frames at {HZ:g} Hz, {stream['objects_per_frame_min']}-"
          f"{stream['objects_per_frame_max']} objects per frame ({stream['simulated_vehicles']} simulated vehicles, "
          f"{stream['simulated_per_frame_mean']:.0f} per frame on average, the rest background), "
          f"{stream['rows']} messages; built in {time.perf_counter() - t0:.0f} s; work directory {work}")
    res = run(map_file, bag, seconds, work)
    s = summarize(res, seconds)
    d = res["final_diagnostics"]
    w = s["window_s"]
    print(f"\nnode resident memory (VmRSS) over {res['wall_s']:.0f} s of replay, sampled every second:")
    print(f"  ready (before the replay): {s['ready_mib']:.1f} MiB")
    print(f"  first {w:.0f} s: mean {s['first_mean_mib']:.1f} MiB, max {s['first_max_mib']:.1f} MiB")
    print(f"  last  {w:.0f} s: mean {s['last_mean_mib']:.1f} MiB, max {s['last_max_mib']:.1f} MiB")
    print(f"  growth, last - first window: {s['growth_mib']:+.2f} MiB (means), {s['growth_max_mib']:+.2f} MiB "
          f"(maxima); last - second window means (after the warm-up): {s['growth_after_warmup_mib']:+.2f} MiB "
          f"(target: flat within 5 MB); max over the run {s['max_mib']:.1f} MiB")
    print(f"  per {w:.0f} s window (means, MiB): {' '.join(f'{m:.1f}' for m in s['window_means_mib'])}")
    print(f"  node CPU: {res['node_cpu_s']:.0f} s in {res['wall_s']:.0f} s = {100 * s['cpu_share']:.0f} % of one core")
    print(f"  diagnostics at the end: frames_processed {d.get('frames_processed')} of {stream['frames']} sent, "
          f"tracked_objects {d.get('tracked_objects')}, pending_frames {d.get('pending_frames')}, "
          f"cycle_time p50/p99 {d.get('cycle_time_p50_ms')}/{d.get('cycle_time_p99_ms')} ms")
    end = load_line()
    print(f"\n{end} (the machine is shared: the CPU figures are noisy)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"benchmark": "node_memory", "machine": info, "load_at_end": end,
                                         "minutes": args.minutes, "objects": args.objects, "stream": stream,
                                         "summary": s, **res}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

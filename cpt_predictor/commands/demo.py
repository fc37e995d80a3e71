"""demo: simulate a roundabout, replay it as a rosbag2 into cpt_predictor_node, show the predictions, summarize.

The README's first command; needs nothing but this package (no licensed data).  Steps:

1. ``simulate``: a synthetic roundabout with CPT drivers (fixed seed) into a work directory
   (``--out``, or a temporary one that is removed at the end);
2. ``bag``: its track file as a rosbag2 of ``nav_msgs/Odometry`` (the node's default input style);
3. ``cpt_predictor_node`` on the scenario's map, ``cpt-predictor replay`` of the bag at ``--rate``
   times real time, both as subprocesses on a ROS domain of the demo's own (localhost only);
4. live: one compact line of the predictions every ``--every`` seconds of recording (``--table``:
   the full ``echo`` table), and a line at each of the generator's decision moments comparing its
   decision with the node's P(pass) then;
5. the summary: frames and pairs predicted, agreement with the generator's decisions
   (:mod:`cpt_predictor.ros.demo_report`), the node's latency and cycle time from ``/diagnostics``.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``demo``."""
    parser.add_argument("--seed", type=int, default=7, help="scenario seed (default 7)")
    parser.add_argument("--duration", type=float, default=90.0, metavar="SECONDS",
                        help="seconds of simulated traffic (default 90)")
    parser.add_argument("--rate", type=float, default=4.0, help="replay speed factor (default 4)")
    parser.add_argument("--every", type=float, default=2.0, metavar="SECONDS",
                        help="a live line every this many seconds of recording (default 2)")
    parser.add_argument("--table", action="store_true", help="live: the full predictions table instead of lines")
    parser.add_argument("--out", metavar="DIR", help="keep the scenario, bag and logs here (default: a temporary "
                        "directory, removed at the end)")
    parser.add_argument("--domain", type=int, default=None, help="ROS domain id (default: a free one in 10..101)")


def run(args: argparse.Namespace) -> int:
    """Run the demo (see the module docstring); 0 if every frame got its predictions document."""
    import shutil
    import tempfile
    import time
    from pathlib import Path

    from cpt_predictor.formats.prediction_document import predictions_table
    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.ros import demo_report as rep
    from cpt_predictor.ros.bag_writer import write_track_bag
    from cpt_predictor.ros.demo_session import DemoSession
    from cpt_predictor.simulate.drivers import model_prob_pass
    from cpt_predictor.simulate.scenario import ScenarioConfig, simulate_scenario, write_scenario

    if not (args.rate > 0 and args.duration > 0 and args.every > 0):
        raise ValueError("--rate, --duration and --every must be > 0")
    t_start = time.monotonic()
    workdir = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="cpt_demo_"))
    workdir.mkdir(parents=True, exist_ok=True)

    def say(text: str = "") -> None:
        print(text, flush=True)

    try:
        # 1-2: the scenario and its bag
        model_path = default_model_path()
        config = ScenarioConfig(kind="roundabout", duration_s=args.duration, seed=args.seed)
        result = simulate_scenario(config, prob_pass=model_prob_pass(load_model(model_path)),
                                   decision_model=f"CPT model from {model_path}")
        files = write_scenario(result, workdir)
        bag = workdir / "bag"
        if bag.exists():
            shutil.rmtree(bag)
        write_track_bag(result.tracks, bag, style="odometry")
        s = result.summary()
        frames = sorted({int(t) for t in result.tracks.timestamp_ms})
        say(f"cpt-predictor demo: a synthetic roundabout (seed {args.seed}), {args.duration:g} s of traffic: "
            f"{s['vehicles']} vehicles, {s['pairs']} target/interacting pairs decided by the generator "
            f"({s['sampled']} sampled from the CPT model, {s['forced']} forced by the situation)")
        say(f"  work directory {workdir}{'' if args.out else ' (removed at the end)'}: map.osm, "
            f"vehicle_tracks_000.csv, decisions.csv, bag/ (nav_msgs/Odometry), node.log, replay.log")

        # 3: node, subscriber, replay
        record = rep.PredictionRecord()
        waiting = sorted(result.decisions, key=lambda d: d.timestamp_ms)  # decision lines not shown yet
        every_ms = round(args.every * 1000)
        next_line = [frames[0] if frames else 0]

        def on_document(doc: dict) -> None:
            record.add(doc)
            t = record.stamps_ms[-1]
            if t >= next_line[0]:
                next_line[0] = t + every_ms
                say("\n".join(predictions_table(doc)) + "\n" if args.table else rep.compact_line(doc))
            # a decision's line once the node predicted the pair after it, or gave up on it
            zones = {k[0] for k in record.pairs}
            for d in [d for d in waiting if d.timestamp_ms <= t]:
                check = rep.decision_checks([d], record, zones)[0]
                if check.node_p_pass is not None or t >= d.timestamp_ms + rep.DECISION_SLACK_MS:
                    waiting.remove(d)
                    say(rep.decision_line(check))

        session = DemoSession(workdir, args.domain, on_document)
        try:
            say(f"  ROS domain {session.domain} (localhost only); starting cpt_predictor_node on map.osm ...")
            # max_frame_lag_ms at its maximum: the demo replays faster than real time and reports every frame (a
            # busy machine's stall would otherwise skip frames by the node's overload rule, docs/faults.md)
            session.start_node(files["map"], input_reliability="reliable", diagnostics_period_s=0.5, frame_quiet_ms=50,
                               max_frame_lag_ms=3_600_000)
            session.spin_until(lambda: int(session.diag.get("predictions_subscribers", 0)) >= 1, 60,
                               "the node to start and this demo to be subscribed", ("node",))
            say(f"  replaying the bag at {args.rate:g}x; P(pass) per pair as target>interacting@zone "
                f"(zone = the map's RightOfWay rule)")
            say("   time  pairs  predictions")
            t_replay = time.monotonic()
            replay = session.start_replay(bag, args.rate)
            session.spin_until(lambda: replay.poll() is not None, args.duration / args.rate + 60,
                               "the replay to finish", ("node",))
            if replay.returncode != 0:
                session.check_alive("replay")
            wall = time.monotonic() - t_replay
            last = frames[-1] if frames else 0
            try:
                session.spin_until(lambda: bool(record.stamps_ms) and record.stamps_ms[-1] >= last, 15,
                                   "the last frame's predictions", ("node",))
            except Exception as exc:  # noqa: BLE001 - report what arrived
                say(f"  warning: {exc}")
            diag = session.fresh_diagnostics()
        finally:
            session.close()

        # 5: the summary
        checks = rep.decision_checks(result.decisions, record, {k[0] for k in record.pairs})
        missing = len(set(frames) - set(record.stamps_ms))
        rejected = {k.removeprefix("rejected."): v for k, v in diag.items() if k.startswith("rejected.")}
        say("")
        say("summary")
        say(f"  replay      {args.duration:g} s of traffic at {args.rate:g}x in {wall:.1f} s wall; "
            f"{len(frames)} frames, {len(record.stamps_ms)} predictions documents received ({missing} missing)")
        if missing:  # say which, and whether the node or the transport lost them
            lost = sorted(set(frames) - set(record.stamps_ms))
            say(f"  missing     frames {', '.join(str(t) for t in lost[:10])}{' ...' if missing > 10 else ''} (ms); "
                f"the node processed {diag.get('frames_processed', '?')} frames, skipped "
                f"{diag.get('frames_skipped', '?')}, published {diag.get('predictions_published', '?')} documents")
        say(f"  pairs       {len(record.pairs)} pairs predicted ({record.pair_frames} pair-frames) in "
            f"{len({k[0] for k in record.pairs})} zones")
        lines = rep.agreement_lines(checks)
        say(f"  agreement   {lines[0]}")
        for line in lines[1:]:
            say(f"              {line}")
        say(f"  latency     last input message of a frame -> its predictions published (node): "
            f"p50 {float(diag['latency_p50_ms']):.1f} ms, p99 {float(diag['latency_p99_ms']):.1f} ms, "
            f"max {float(diag['latency_max_ms']):.1f} ms; cycle time p50 {float(diag['cycle_time_p50_ms']):.1f} ms, "
            f"p99 {float(diag['cycle_time_p99_ms']):.1f} ms (last 1000 frames)")
        late = int(diag.get("late_samples_added", 0))
        say(f"  input       {', '.join(f'{k} {v}' for k, v in rejected.items()) or 'no input rejected'}; "
            f"{late} late sample{'s' if late != 1 else ''} (a vehicle's first, or after its frame was processed: "
            f"kept in the history without a prediction)")
        say(f"  total       {time.monotonic() - t_start:.1f} s" + (f"; files kept in {workdir}" if args.out else ""))
        return 0 if missing == 0 else 1
    finally:
        if not args.out:
            shutil.rmtree(workdir, ignore_errors=True)

"""``cpt-predictor replay``: a bag played into a subscriber process (real rclpy, separate processes)."""

import json
import signal
import time

import numpy as np
import pytest
from ros_tools_support import CLI, ros_env, run_cli, small_table, start, start_probe, stop, unique_prefix

from cpt_predictor.formats.track_messages import (
    ODOMETRY_TOPIC,
    ODOMETRY_TYPE,
    POSE_TYPE,
    pose_topic,
    track_id_from_pose_topic,
)
from cpt_predictor.ros.bag_writer import write_track_bag

pytestmark = pytest.mark.timeout(150)  # generous: process tests on a loaded machine


def _bag(tmp_path, style="odometry", storage="sqlite3", **kw):
    table = small_table(**kw)
    bag = tmp_path / f"bag_{style}_{storage}"
    write_track_bag(table, bag, storage=storage, style=style)
    return table, bag


def _replay(bag, env, prefix, topics, *extra):
    """Start a replay with its topics and /clock remapped under ``prefix`` (see unique_prefix)."""
    remaps = [a for t in [*topics, "/clock"] for a in ("--remap", f"{t}:={prefix}{t}")]
    return start([*CLI, "replay", str(bag), "--wait-subscribers", "10", *remaps, *extra], env)


def _probe(tmp_path, env, msgtype, expected, topics, prefix):
    return start_probe(tmp_path, env, msgtype, expected, 10, [prefix + t for t in topics], prefix + "/clock")


@pytest.mark.parametrize(("style", "storage"), [("odometry", "sqlite3"), ("pose", "mcap")])
def test_replay_delivers_every_message_on_time_with_clock(tmp_path, style, storage):
    table, bag = _bag(tmp_path, style, storage)  # 3 tracks, 3.6 s of recording
    env = ros_env()
    rate = 8.0
    if style == "odometry":
        msgtype, topics = ODOMETRY_TYPE, [ODOMETRY_TOPIC]
    else:
        msgtype, topics = POSE_TYPE, [pose_topic(i) for i in table.track_ids()]
    prefix = unique_prefix()
    probe, out = _probe(tmp_path, env, msgtype, len(table), topics, prefix)
    player = _replay(bag, env, prefix, topics, "--rate", str(rate))
    _, err = stop(player, 60)
    assert player.returncode == 0, err
    assert f"replayed {len(table)} messages" in err and "achieved rate" in err
    _, perr = stop(probe, 60)
    assert probe.returncode == 0, perr
    got = json.loads(out.read_text())

    msgs = got["messages"]
    want = sorted(zip(table.track_id.tolist(), (table.timestamp_ms * 1_000_000).tolist(), strict=True))
    stamps = sorted(m[2] for m in msgs)
    assert len(msgs) == len(table), (len(msgs), len(table), err)
    assert stamps == sorted(t for _, t in want)
    if style == "pose":  # each track's messages on its own topic
        assert sorted((track_id_from_pose_topic(m[0][len(prefix):]), m[2]) for m in msgs) == want

    # timing: wall arrival vs recorded stamp follows 1/rate (recording 3.5 s -> 0.44 s wall). What holds
    # on any machine, idle or loaded: most messages keep the pace (the median lag), and the replay is never
    # early (pacing) -- a stall of the replay or the probe (other work on the cores) only makes it late, so
    # the upper bounds are generous (seconds), not a fraction of the 0.44 s.
    for topic in topics:  # in recorded order per topic (DDS orders nothing across topics)
        on_topic = [m[2] for m in sorted(msgs, key=lambda m: m[1]) if m[0] == prefix + topic]
        assert on_topic == sorted(on_topic), f"{topic}: messages arrived out of recorded order"
    wall = np.array([m[1] for m in msgs])
    rec = np.array([m[2] for m in msgs]) / 1e9
    order = np.argsort(rec, kind="stable")
    wall, rec = wall[order] - wall.min(), rec[order] - rec.min()
    lag = wall - rec / rate
    lag = np.abs(lag - np.median(lag))  # offset-free: a late first message shifts nothing
    assert np.median(lag) < 0.1 and np.max(lag) < 3.0, lag
    assert 0.8 * (rec[-1] / rate) < wall[-1] < rec[-1] / rate + 3.0, (wall[-1], rec[-1] / rate)

    # /clock: monotonic, spans the recording, published at least at the message steps
    clock = np.array([c[1] for c in got["clock"]], dtype=np.int64)
    assert clock.size >= len(np.unique(table.timestamp_ms)), clock
    assert np.all(np.diff(clock) >= 0), clock
    assert clock[0] == table.timestamp_ms.min() * 1_000_000, clock[:5]
    assert clock[-1] == table.timestamp_ms.max() * 1_000_000, clock[-5:]


def test_replay_start_skips_the_beginning(tmp_path):
    table, bag = _bag(tmp_path)
    start_s = 2.0
    keep = table.timestamp_ms >= table.timestamp_ms.min() + 1000 * start_s
    env = ros_env()
    prefix = unique_prefix()
    probe, out = _probe(tmp_path, env, ODOMETRY_TYPE, int(keep.sum()), [ODOMETRY_TOPIC], prefix)
    player = _replay(bag, env, prefix, [ODOMETRY_TOPIC], "--rate", "10", "--start", str(start_s))
    _, err = stop(player, 60)
    assert player.returncode == 0, err
    _, perr = stop(probe, 60)
    assert probe.returncode == 0, perr
    got = json.loads(out.read_text())
    assert sorted(m[2] for m in got["messages"]) == sorted((table.timestamp_ms[keep] * 1_000_000).tolist())
    clock = [c[1] for c in got["clock"]]
    assert min(clock) == (table.timestamp_ms.min() + 1000 * start_s) * 1_000_000


def test_replay_loop_jumps_back_and_stops_on_sigterm(tmp_path):
    table, bag = _bag(tmp_path, n_tracks=1, steps=10)  # 0.9 s of recording -> 0.09 s per pass at rate 10
    env = ros_env()
    prefix = unique_prefix()
    probe, out = _probe(tmp_path, env, ODOMETRY_TYPE, 5 * len(table), [ODOMETRY_TOPIC], prefix)
    player = _replay(bag, env, prefix, [ODOMETRY_TOPIC], "--rate", "10", "--loop")
    _, perr = stop(probe, 60)  # returns once 5 passes' worth of messages arrived
    assert probe.returncode == 0, perr
    player.send_signal(signal.SIGTERM)
    _, err = stop(player, 60)
    assert player.returncode == 0, err
    assert "(interrupted)" in err
    passes = int(err.split(" pass(es)")[0].rsplit(" ", 1)[-1])
    assert passes >= 5
    got = json.loads(out.read_text())
    stamps = np.array([m[2] for m in got["messages"]])
    assert np.sum(np.diff(stamps) < 0) >= 4  # each new pass starts over
    clock = np.array([c[1] for c in got["clock"]])
    assert np.sum(np.diff(clock) < 0) >= 4 and clock.min() == table.timestamp_ms.min() * 1_000_000


def test_replay_without_clock_and_bad_arguments(tmp_path):
    table, bag = _bag(tmp_path, n_tracks=1, steps=5)
    env = ros_env()
    prefix = unique_prefix()
    probe, out = _probe(tmp_path, env, ODOMETRY_TYPE, len(table), [ODOMETRY_TOPIC], prefix)
    t0 = time.monotonic()
    player = _replay(bag, env, prefix, [ODOMETRY_TOPIC], "--rate", "4", "--no-clock")
    _, err = stop(player, 60)
    replay_s = time.monotonic() - t0
    assert player.returncode == 0, err
    assert "0 /clock messages" in err
    _, perr = stop(probe, 60)
    assert probe.returncode == 0, perr
    got = json.loads(out.read_text())
    assert len(got["messages"]) == len(table) and got["clock"] == []
    assert replay_s < 40  # 5 samples at rate 4 (~1 s): generous for a loaded machine

    r = run_cli("replay", str(tmp_path), env=env)
    assert r.returncode == 1 and "not a rosbag2 directory" in r.stderr
    r = run_cli("replay", str(bag), "--start", "99", env=env)
    assert r.returncode == 1 and "past the end" in r.stderr
    r = run_cli("replay", str(bag), "--rate", "0", env=env)
    assert r.returncode == 1 and "--rate" in r.stderr
    r = run_cli("replay", str(bag), "--remap", "/a/b", env=env)
    assert r.returncode == 1 and "FROM:=TO" in r.stderr

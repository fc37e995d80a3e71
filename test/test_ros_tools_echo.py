"""``cpt-predictor echo``: a publisher process of predictions documents, echo processes printing them."""

import json
import sys
import time

import pytest
from ros_tools_support import CLI, ros_env, start, stop, unique_prefix

from cpt_predictor.formats.prediction_document import parse_predictions_document, predictions_document

pytestmark = pytest.mark.timeout(150)  # generous: process tests on a loaded machine

#: ``publisher.py TOPIC SUBSCRIBERS FILE``: waits for SUBSCRIBERS subscriptions on TOPIC, publishes
#: each line of FILE as a std_msgs/String, waits for the acknowledgements.
PUBLISHER = r"""
import sys, time
import rclpy
from rclpy.duration import Duration
from std_msgs.msg import String
topic, subscribers, docs = sys.argv[1], int(sys.argv[2]), open(sys.argv[3]).read().split("\n")
rclpy.init()
try:
    node = rclpy.create_node("doc_publisher")
    pub = node.create_publisher(String, topic, 10)
    deadline = time.monotonic() + 30  # generous: a loaded machine discovers slowly
    while pub.get_subscription_count() < subscribers and time.monotonic() < deadline:
        time.sleep(0.02)
    print("matched", pub.get_subscription_count(), flush=True)
    # Delivery does not rest on a pause: the writer (reliable, depth 10 >= the documents) keeps every
    # document until each matched reader acknowledged it, so a reader that matches this writer only
    # later still gets them; wait_for_all_acked waits for that (generous for a loaded machine).
    time.sleep(0.2)  # only makes the usual case take the fast path
    for d in docs:
        pub.publish(String(data=d))
        time.sleep(0.02)
    pub.wait_for_all_acked(Duration(seconds=30))
    node.destroy_node()
finally:
    rclpy.try_shutdown()
"""


def _pair(target, p_pass):
    return dict(
        zone_id="entry_1", target_id=target, interacting_id=40 + target, timestamp_ms=1000 + target,
        p_pass=p_pass, p_yield=1 - p_pass, v_pass=0.7, v_yield=0.3, p_interacting_yields=0.55,
        ttc_target=2.5, ttc_interacting=float("inf"), s_target=-12.0, s_interacting=-20.5,
        decision="pass" if p_pass >= 0.5 else "yield",
    )


def test_echo_prints_documents_and_survives_malformed_ones(tmp_path):
    topic = unique_prefix() + "/predictions"  # no stray node on this domain can publish here
    valid = [
        predictions_document(1.0, [_pair(11, 0.9)]),
        predictions_document(1.1, [_pair(11, 0.2), _pair(12, 0.6)]),
        predictions_document(1.2, []),
    ]
    malformed = ["{not json", json.dumps({"schema": "cpt_predictor/predictions", "version": 1, "stamp": 1})]
    sent = [valid[0], malformed[0], valid[1], malformed[1], valid[2]]
    docs = tmp_path / "docs.txt"
    docs.write_text("\n".join(sent))
    script = tmp_path / "publisher.py"
    script.write_text(PUBLISHER)
    env = ros_env()
    as_json = start([*CLI, "echo", "--topic", topic, "--json", "--count", "3", "--timeout", "60"], env)
    as_table = start([*CLI, "echo", "--topic", topic, "--count", "3", "--timeout", "60"], env)
    pub = start([sys.executable, str(script), topic, "2", str(docs)], env)
    out_pub, err_pub = stop(pub, 70)
    assert pub.returncode == 0 and "matched 2" in out_pub, err_pub

    out, err = stop(as_json, 60)
    assert as_json.returncode == 0, err
    lines = out.splitlines()
    assert lines == valid  # raw documents, one per line, malformed ones left out
    assert [parse_predictions_document(line)["stamp"] for line in lines] == [1.0, 1.1, 1.2]
    assert "malformed predictions document" in err and "not JSON" in err
    assert "3 document(s), 2 malformed" in err

    out, err = stop(as_table, 60)
    assert as_table.returncode == 0, err
    blocks = out.strip().split("\n\n")
    assert len(blocks) == 3
    assert blocks[0].splitlines()[0] == "stamp 1.000 s  frame map  1 pair"
    rows = blocks[1].splitlines()[2:]
    assert [r.split()[1] for r in rows] == ["11", "12"]
    assert "yield" in rows[0] and "PASS" in rows[1] and "0.600" in rows[1]
    assert rows[0].split()[8] == "-"  # ttc_interacting inf -> null -> "-"
    assert blocks[2] == "stamp 1.200 s  frame map  0 pairs"
    assert "2 malformed" in err


def test_echo_times_out_without_a_publisher():
    t0 = time.monotonic()
    topic = unique_prefix() + "/predictions"
    p = start([*CLI, "echo", "--topic", topic, "--count", "1", "--timeout", "1.5"], ros_env())
    out, err = stop(p, 60)
    assert p.returncode == 1 and out == ""
    assert "0 document(s)" in err and "--count 1 not reached" in err
    assert 1.5 <= time.monotonic() - t0 < 40  # never before its timeout; the upper bound generous (load)

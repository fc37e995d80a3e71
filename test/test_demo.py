"""``cpt-predictor demo`` end to end (short), and the report it prints (pure functions)."""

from __future__ import annotations

import subprocess
from types import SimpleNamespace

import pytest
from node_support import CLI_EXE
from ros_tools_support import ROOT, ros_env

from cpt_predictor.ros.demo_report import (
    DECISION_SLACK_MS,
    PredictionRecord,
    agreement_lines,
    compact_line,
    decision_checks,
    decision_line,
    zone_key,
)


def _doc(t_ms, *pairs):
    return {"schema": "cpt_predictor/predictions", "version": 1, "stamp": t_ms / 1000, "frame_id": "map",
            "pairs": [{"zone_id": z, "target_id": tid, "interacting_id": iid, "timestamp_ms": t_ms, "p_pass": p}
                      for z, tid, iid, p in pairs]}


def _decision(tid, iid, zone, t_ms, decision, kind="sampled", p=0.5):
    return SimpleNamespace(target_id=tid, interacting_id=iid, zone_id=zone, timestamp_ms=t_ms, kind=kind,
                           decision=decision, p_pass=p)


def test_decisions_are_checked_at_the_first_prediction_within_the_slack_and_at_the_last():
    rec = PredictionRecord()
    rec.add(_doc(1000, ("rule_50001", 3, 2, 0.9)))
    rec.add(_doc(1100, ("rule_50001", 3, 2, 0.8), ("rule_50002", 5, 4, 0.3)))
    rec.add(_doc(1200, ("rule_50001", 3, 2, 0.2)))
    rec.add(_doc(9000))
    assert rec.stamps_ms == [1000, 1100, 1200, 9000] and rec.pair_frames == 4
    zones = {k[0] for k in rec.pairs}
    checks = decision_checks([
        _decision(3, 2, 50001, 1100, "pass", p=0.75),  # predicted at the moment: 0.8 -> agrees; final 0.2
        _decision(5, 4, 50002, 1100 - DECISION_SLACK_MS, "yield", "forced_turn"),  # first within the slack
        _decision(5, 4, 50002, 1101, "yield"),  # nothing at or after 1101
        _decision(7, 6, 50000, 1000, "pass"),  # never predicted
    ], rec, zones)
    a, b, c, d = checks
    assert (a.node_p_pass, a.agrees, a.final_p_pass, a.final_agrees) == (0.8, True, 0.2, False)
    assert (b.node_p_pass, b.node_stamp_ms, b.agrees) == (0.3, 1100, True)
    assert c.node_p_pass is None and c.agrees is None and c.final_agrees is True
    assert d.node_p_pass is None and d.final_p_pass is None and d.zone == "rule_50000"
    assert "node P(pass) 0.80 PASS -> agrees (generator's model 0.75)" in decision_line(a)
    assert "(1.0 s later)" in decision_line(b)
    assert "no prediction within 1 s" in decision_line(c)
    lines = agreement_lines(checks)
    assert lines[0].startswith("at the decision moment: 2/2 (100%) of the 4 generator pairs (2 not predicted")
    assert "sampled from the CPT model 1/1 (100%), forced by the situation 1/1 (100%)" in lines[1]
    assert lines[2].startswith("final prediction: 2/3 (67%) (1 pairs never predicted)")
    assert "median 0.125, max 0.200" in lines[3]  # |0.8 - 0.75|, |0.3 - 0.5|


def test_zone_key_matches_the_node_zone_ids():
    assert zone_key(50001, ["rule_50000", "rule_50001"]) == "rule_50001"
    assert zone_key("entry_1", ["entry_1"]) == "entry_1"
    assert zone_key(7, []) == "rule_7"


def test_compact_line_sorts_pairs_and_fits_the_width():
    doc = _doc(23400, ("rule_50002", 7, 2, 0.6), ("rule_50001", 3, 2, 0.04))
    line = compact_line(doc)
    assert line == "   23.4 s   2 pairs  3>2@50001 0.04 yield | 7>2@50002 0.60 PASS"
    many = _doc(100, *[("rule_50000", i, 99, 0.5) for i in range(40)])
    assert len(compact_line(many, width=80)) == 80 and compact_line(many, width=80).endswith("...")
    assert compact_line(_doc(100)) == "    0.1 s   0 pairs"


@pytest.mark.timeout(120)
def test_demo_runs_end_to_end_and_ends_with_a_summary(tmp_path):
    out = tmp_path / "demo"
    p = subprocess.run([*CLI_EXE, "demo", "--duration", "40", "--rate", "8", "--every", "5", "--out", str(out)],
                       capture_output=True, text=True, timeout=100, cwd=ROOT, env=ros_env())
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    text = p.stdout
    assert "cpt-predictor demo: a synthetic roundabout (seed 7), 40 s of traffic" in text
    summary = text[text.index("\nsummary\n"):]
    assert "predictions documents received (0 missing)" in summary
    assert "at the decision moment:" in summary and "final prediction:" in summary
    assert "latency     last input message of a frame -> its predictions published (node): p50" in summary
    assert "no input rejected" in summary
    assert " decision " in text and "pairs" in text  # live lines: decision moments and predictions
    assert {f.name for f in out.iterdir()} >= {"map.osm", "vehicle_tracks_000.csv", "decisions.csv", "bag",
                                               "node.log", "replay.log"}

"""What ``cpt-predictor demo`` shows: compact live lines, the node's predictions per pair, the summary.

No ROS import: the demo's subscriber feeds every predictions document (parsed, schema of
:mod:`cpt_predictor.formats.prediction_document`) to :class:`PredictionRecord`; the summary compares the
recorded predictions with the synthetic generator's ground-truth decisions (``decisions.csv`` of
``cpt-predictor simulate``, :class:`cpt_predictor.simulate.scenario.DecisionRecord`).

Agreement is counted twice per ground-truth pair (target, interacting, zone):

* *at the decision moment*: the node's first P(pass) of the pair at or after the decision's
  ``timestamp_ms`` (the first sample at which the generator saw the pair and chose) and at most
  :data:`DECISION_SLACK_MS` later, thresholded at 0.5, against the decision — the honest number:
  the node has seen (nearly) only the 1 s before the choice.  The slack covers a vehicle that has
  just joined its path: the node needs a full 1 s window on the path first;
* *final*: the node's last prediction of the pair (just before it leaves the node's range, e.g. the
  target reaching the conflict point), which has seen the choice being carried out.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cpt_predictor.formats.prediction_document import decision_label, decision_of

PairId = tuple[str, int, int]  # (zone id, target id, interacting id)
#: How much later than the decision moment the node's first prediction may come (ms).
DECISION_SLACK_MS = 1000


@dataclass
class PairHistory:
    """The node's predictions of one pair: P(pass) per stamp (ms), in arrival order."""

    p_pass: dict[int, float] = field(default_factory=dict)

    @property
    def final(self) -> tuple[int, float]:
        """(stamp, P(pass)) of the latest prediction."""
        t = max(self.p_pass)
        return t, self.p_pass[t]

    def first_from(self, t_ms: int, slack_ms: int = DECISION_SLACK_MS) -> tuple[int, float] | None:
        """(stamp, P(pass)) of the first prediction in [t_ms, t_ms + slack_ms], or None."""
        times = [t for t in self.p_pass if t_ms <= t <= t_ms + slack_ms]
        return (min(times), self.p_pass[min(times)]) if times else None


@dataclass
class PredictionRecord:
    """Every document of a run, condensed: per pair its P(pass) series; frame stamps seen."""

    pairs: dict[PairId, PairHistory] = field(default_factory=dict)
    stamps_ms: list[int] = field(default_factory=list)
    pair_frames: int = 0

    def add(self, doc: Mapping[str, Any]) -> None:
        """Record one parsed predictions document."""
        t = round(float(doc["stamp"]) * 1000)
        self.stamps_ms.append(t)
        for p in doc["pairs"]:
            key = (str(p["zone_id"]), int(p["target_id"]), int(p["interacting_id"]))
            self.pairs.setdefault(key, PairHistory()).p_pass[t] = p["p_pass"]
            self.pair_frames += 1


def zone_key(zone_id: int | str, zones: Iterable[str]) -> str:
    """The node's zone id of a generator zone id (``50001`` -> ``rule_50001``, matched by suffix)."""
    z = str(zone_id)
    for name in zones:
        if name == z or name.endswith(f"_{z}"):
            return name
    return f"rule_{z}"


@dataclass(frozen=True)
class DecisionCheck:
    """One ground-truth pair against the node's predictions (None: the node did not predict it then)."""

    target_id: int
    interacting_id: int
    zone: str
    timestamp_ms: int
    kind: str
    decision: str
    generator_p_pass: float
    node_p_pass: float | None
    final_p_pass: float | None
    node_stamp_ms: int | None = None

    @staticmethod
    def _agrees(p: float | None, decision: str) -> bool | None:
        return None if p is None else decision_of(p) == decision

    @property
    def agrees(self) -> bool | None:
        """The node's decision at the decision moment equals the generator's (None: no prediction)."""
        return self._agrees(self.node_p_pass, self.decision)

    @property
    def final_agrees(self) -> bool | None:
        """The node's last decision for the pair equals the generator's (None: never predicted)."""
        return self._agrees(self.final_p_pass, self.decision)


def decision_checks(decisions: Sequence[Any], record: PredictionRecord, zones: Iterable[str]) -> list[DecisionCheck]:
    """One :class:`DecisionCheck` per ground-truth decision (``DecisionRecord``-like objects)."""
    zones = list(zones)
    out = []
    for d in decisions:
        zone = zone_key(d.zone_id, zones)
        hist = record.pairs.get((zone, int(d.target_id), int(d.interacting_id)))
        first = None if hist is None else hist.first_from(int(d.timestamp_ms))
        out.append(DecisionCheck(
            target_id=int(d.target_id), interacting_id=int(d.interacting_id), zone=zone,
            timestamp_ms=int(d.timestamp_ms), kind=str(d.kind), decision=str(d.decision),
            generator_p_pass=float(d.p_pass),
            node_p_pass=None if first is None else first[1],
            final_p_pass=None if hist is None else hist.final[1],
            node_stamp_ms=None if first is None else first[0],
        ))
    return out


def _decision_word(p: float) -> str:
    return decision_label(decision_of(p))


def compact_line(doc: Mapping[str, Any], width: int = 120) -> str:
    """One line of a document: time, number of pairs, then ``T>I@zone P(pass) decision`` per pair."""
    pairs = sorted(doc["pairs"], key=lambda p: (str(p["zone_id"]), p["target_id"], p["interacting_id"]))
    head = f"{doc['stamp']:7.1f} s {len(pairs):3d} pair{'s' if len(pairs) != 1 else ' '}"
    parts = [f"{p['target_id']}>{p['interacting_id']}@{str(p['zone_id']).removeprefix('rule_')} "
             f"{p['p_pass']:.2f} {_decision_word(p['p_pass'])}" for p in pairs]
    line = head + ("  " + " | ".join(parts) if parts else "")
    return line if len(line) <= width else line[: width - 3] + "..."


def decision_line(check: DecisionCheck) -> str:
    """The live line of a ground-truth decision moment."""
    gen = f"generator {check.decision.upper() if check.decision == 'pass' else check.decision} ({check.kind})"
    head = (f"{check.timestamp_ms / 1000:7.1f} s  decision {check.target_id} vs {check.interacting_id} at "
            f"{check.zone.removeprefix('rule_')}: {gen}")
    if check.node_p_pass is None:
        return head + f"; node: no prediction within {DECISION_SLACK_MS / 1000:g} s"
    verdict = "agrees" if check.agrees else "DISAGREES"
    late = check.node_stamp_ms - check.timestamp_ms if check.node_stamp_ms is not None else 0
    when = f" ({late / 1000:.1f} s later)" if late else ""
    return (f"{head}; node{when} P(pass) {check.node_p_pass:.2f} {_decision_word(check.node_p_pass)} -> {verdict} "
            f"(generator's model {check.generator_p_pass:.2f})")


def _ratio(n: int, d: int) -> str:
    return f"{n}/{d} ({100.0 * n / d:.0f}%)" if d else "0/0"


def agreement_lines(checks: Sequence[DecisionCheck]) -> list[str]:
    """Summary lines of the agreement with the ground truth (see the module docstring)."""
    at = [c for c in checks if c.node_p_pass is not None]
    final = [c for c in checks if c.final_p_pass is not None]
    sampled = [c for c in at if c.kind == "sampled"]
    lines = [
        f"at the decision moment: {_ratio(sum(bool(c.agrees) for c in at), len(at))} of the {len(checks)} "
        f"generator pairs ({len(checks) - len(at)} not predicted within {DECISION_SLACK_MS / 1000:g} s of it)",
        f"  sampled from the CPT model {_ratio(sum(bool(c.agrees) for c in sampled), len(sampled))}, forced by the "
        f"situation {_ratio(sum(bool(c.agrees) for c in at if c.kind != 'sampled'), len(at) - len(sampled))} "
        f"(rules the model does not know: order, zipper, blocked zone, braking limits)",
        f"final prediction: {_ratio(sum(bool(c.final_agrees) for c in final), len(final))} "
        f"({len(checks) - len(final)} pairs never predicted)",
    ]
    if at:
        diff = np.abs(np.array([c.node_p_pass - c.generator_p_pass for c in at]))
        lines.append(f"node P(pass) vs the generator's own model at the decision moment: |difference| median "
                     f"{np.median(diff):.3f}, max {diff.max():.3f} (same CPT model; the windows differ by the "
                     f"path projection)")
    return lines

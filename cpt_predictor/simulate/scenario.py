"""Synthetic INTERACTION-style scenarios: one run of the traffic on a synthetic map, and its files.

:func:`simulate_scenario` drives the traffic of :mod:`cpt_predictor.simulate.traffic` (the rules:
arrivals, car following, pairs and their pass/yield decisions) on a roundabout or a merge map
(:func:`build_map`) for ``duration_s`` and returns a :class:`ScenarioResult`: the INTERACTION-format
tracks and the ground truth of every decision.  :func:`write_scenario` writes the map, the tracks and
``decisions.csv`` (:func:`write_decisions` / :func:`read_decisions`).  A seed fixes the files byte for byte.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from cpt_predictor.simulate.drivers import ProbPass, ttc_rule_prob_pass_window
from cpt_predictor.simulate.map_builder import SyntheticMap, write_map
from cpt_predictor.simulate.traffic import (
    DT,
    KINDS,
    MAX_DECEL,
    PASS,
    YIELD,
    DecisionRecord,
    ScenarioConfig,
    Traffic,
)

__all__ = ["DECISION_COLUMNS", "DT", "KINDS", "MAX_DECEL", "PASS", "YIELD", "DecisionRecord", "ScenarioConfig",
           "ScenarioResult", "build_map", "read_decisions", "simulate_scenario", "write_decisions", "write_scenario"]


@dataclass
class ScenarioResult:
    """What :func:`simulate_scenario` produces."""

    config: ScenarioConfig
    synthetic_map: SyntheticMap
    tracks: object  # cpt_predictor.data.tracks.TrackTable
    decisions: list[DecisionRecord]
    decision_model: str
    n_vehicles: int
    decision_free_ids: list[int] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        """Counts: vehicles, pairs, sampled/forced, pass/yield, decision-free vehicles."""
        sampled = [d for d in self.decisions if d.kind == "sampled"]
        return {
            "vehicles": self.n_vehicles,
            "rows": len(self.tracks),
            "pairs": len(self.decisions),
            "sampled": len(sampled),
            "sampled_pass": sum(d.decision == PASS for d in sampled),
            "sampled_yield": sum(d.decision == YIELD for d in sampled),
            "forced": len(self.decisions) - len(sampled),
            "forced_pass": sum(d.decision == PASS for d in self.decisions if d.kind != "sampled"),
            "forced_yield": sum(d.decision == YIELD for d in self.decisions if d.kind != "sampled"),
            "decision_free_vehicles": len(self.decision_free_ids),
        }


def build_map(kind: str) -> SyntheticMap:
    """The default synthetic map of ``kind`` (roundabout or merge)."""
    if kind == "roundabout":
        from cpt_predictor.simulate.roundabout_map import build_roundabout_map

        return build_roundabout_map()
    if kind == "merge":
        from cpt_predictor.simulate.merge_map import build_merge_map

        return build_merge_map()
    raise ValueError(f"kind = {kind!r}: expected one of {', '.join(KINDS)}")


def simulate_scenario(
    config: ScenarioConfig,
    prob_pass: ProbPass = ttc_rule_prob_pass_window,
    decision_model: str = "ttc_rule",
    synthetic_map: SyntheticMap | None = None,
) -> ScenarioResult:
    """Run one scenario; ``prob_pass`` is the decision model (default: the TTC rule)."""
    smap = synthetic_map if synthetic_map is not None else build_map(config.kind)
    traffic = Traffic(config, smap, prob_pass)
    for frame in range(int(round(config.duration_s / DT))):
        traffic.step(frame)
    tracks, decisions, vehicle_ids = traffic.finish()
    in_pairs = {r.target_id for r in decisions} | {r.interacting_id for r in decisions}
    return ScenarioResult(
        config=config,
        synthetic_map=smap,
        tracks=tracks,
        decisions=decisions,
        decision_model=decision_model,
        n_vehicles=len(vehicle_ids),
        decision_free_ids=[i for i in vehicle_ids if i not in in_pairs],
    )


DECISION_COLUMNS = tuple(f.name for f in fields(DecisionRecord))


def write_decisions(records: Sequence[DecisionRecord], path: str | Path) -> None:
    """Write the ground-truth pairs as CSV (columns :data:`DECISION_COLUMNS`)."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=DECISION_COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in records:
            row = asdict(r)
            for k, val in row.items():
                if isinstance(val, float):
                    row[k] = f"{val:.6f}" if k == "p_pass" else f"{val:.3f}"
            w.writerow(row)


def read_decisions(path: str | Path) -> list[DecisionRecord]:
    """Read a ``decisions.csv`` written by :func:`write_decisions`; errors name the file and line."""
    path = Path(path)
    types = {f.name: f.type for f in fields(DecisionRecord)}
    out = []
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != DECISION_COLUMNS:
            raise ValueError(f"{path}: header {reader.fieldnames} is not {list(DECISION_COLUMNS)}")
        for line, row in enumerate(reader, start=2):
            try:
                vals = {}
                for k, text in row.items():
                    t = types[k]
                    vals[k] = int(text) if t == "int" else float(text) if t == "float" else str(text)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path}:{line}: bad value in decisions file: {exc}") from None
            out.append(DecisionRecord(**vals))
    return out


def write_scenario(result: ScenarioResult, out_dir: str | Path) -> dict[str, Path]:
    """Write ``map.osm``, ``vehicle_tracks_000.csv`` and ``decisions.csv`` into ``out_dir``."""
    from cpt_predictor.data.tracks import write_tracks

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "map": out / "map.osm",
        "tracks": out / "vehicle_tracks_000.csv",
        "decisions": out / "decisions.csv",
    }
    write_map(result.synthetic_map, files["map"])
    write_tracks(result.tracks, files["tracks"])
    write_decisions(result.decisions, files["decisions"])
    return files

"""Synthetic scenarios: Lanelet2 maps of a roundabout or a merge, and INTERACTION-format tracks.

The project's tests and demo cannot use the INTERACTION data (its licence), so this package
makes look-alike data: :mod:`~cpt_predictor.simulate.roundabout_map` and
:mod:`~cpt_predictor.simulate.merge_map` build maps with RightOfWay rules,
:mod:`~cpt_predictor.simulate.scenario` runs traffic on them (:mod:`~cpt_predictor.simulate.traffic`)
whose merging drivers choose to pass or yield by sampling a given decision model
(:mod:`~cpt_predictor.simulate.drivers`), and records the ground truth of every choice.  Pure Python, no ROS.
"""

from cpt_predictor.simulate.drivers import PairWindow, ProbPass, model_prob_pass, ttc_rule_prob_pass_window
from cpt_predictor.simulate.map_builder import ConflictZoneSpec, SyntheticMap, load_map, write_map
from cpt_predictor.simulate.scenario import (
    DecisionRecord,
    ScenarioConfig,
    ScenarioResult,
    build_map,
    read_decisions,
    simulate_scenario,
    write_decisions,
    write_scenario,
)

__all__ = [
    "ConflictZoneSpec",
    "DecisionRecord",
    "PairWindow",
    "ProbPass",
    "ScenarioConfig",
    "ScenarioResult",
    "SyntheticMap",
    "build_map",
    "load_map",
    "model_prob_pass",
    "read_decisions",
    "simulate_scenario",
    "ttc_rule_prob_pass_window",
    "write_decisions",
    "write_map",
    "write_scenario",
]

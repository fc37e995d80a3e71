"""The node's parameter table: one source for the node, ``predict`` and the parameter file (no ROS needed).

The parameter file and its schema: ``test_parameter_schema.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cpt_predictor.online.frame_assembler import AssemblerConfig
from cpt_predictor.online.predictor import PredictorConfig
from cpt_predictor.ros.parameters import BY_NAME, PARAMETERS, choice_problem

ROOT = Path(__file__).resolve().parents[1]


def test_defaults_come_from_the_core_configs():
    p, a = PredictorConfig(), AssemblerConfig()
    assert BY_NAME["max_target_dist_m"].default == p.max_target_dist_m
    assert BY_NAME["max_interacting_dist_m"].default == p.max_interacting_dist_m
    assert BY_NAME["history_s"].default * 1000 == p.window * p.dt_ms
    assert BY_NAME["time_jump_ms"].default == a.time_jump_ms and BY_NAME["frame_quiet_ms"].default == a.frame_quiet_ms


@pytest.mark.parametrize("spec", PARAMETERS, ids=lambda s: s.name)
def test_every_default_is_in_its_own_range_and_choices(spec):
    if spec.range is not None:
        assert spec.range[0] <= spec.default <= spec.range[1]
    assert choice_problem(spec.name, spec.default) is None
    assert spec.description


def test_a_string_outside_its_choices_is_named():
    assert "input_style must be one of odometry, pose" in choice_problem("input_style", "lidar")


def test_the_readme_table_is_the_declaration_table():
    from cpt_predictor.ros.parameters import markdown_table

    text = (ROOT / "README.md").read_text()
    table = text.split("<!-- parameters:begin -->\n", 1)[1].split("<!-- parameters:end -->", 1)[0]
    assert table == markdown_table(), "regenerate the README's parameter table (see the Parameters section)"

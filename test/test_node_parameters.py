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


def _values(**changes):
    values = {p.name: (list(p.default) if isinstance(p.default, tuple) else p.default) for p in PARAMETERS}
    values.update({"map_file": "some/map.osm", **changes})
    return values


def test_node_settings_work_out_the_units_and_the_ego_once():
    from cpt_predictor.ros.parameters import node_settings

    s = node_settings(_values(history_s=2.0, dt_s=0.05, stale_timeout_s=1.5, max_target_dist_m=30.0,
                              frame_quiet_ms=25, input_style="pose"))
    assert (s.predictor.window, s.predictor.dt_ms, s.predictor.stale_ms) == (40, 50, 1500)
    assert s.predictor.max_target_dist_m == 30.0 and s.assembler.frame_quiet_ms == 25
    assert not s.assembler.single_stream and s.assembler.map_box is None
    assert s.assembler_config((0.0, 0.0, 1.0, 1.0)).map_box == (0.0, 0.0, 1.0, 1.0)
    # the ego only with its topic, the same id for the assembler and the rows
    assert s.ego_id == "" and s.assembler.ego_id == "" and s.row_options([]).ego_id == ""
    ego = node_settings(_values(use_ego_odometry=True, ego_id="av", predict_ego_decision=True,
                                publish_modes=False))
    assert ego.ego_id == ego.assembler.ego_id == ego.row_options([]).ego_id == "av"
    assert ego.row_options([]).predict_ego_decision and ego.row_options([]).mode_paths is None
    # the modes: Autoware's 15 s at 0.5 s unless set
    assert (s.mode_output.horizon_s, s.mode_output.step_s, s.mode_output.steps) == (15.0, 0.5, 30)
    assert s.row_options([]).mode_output == s.mode_output and s.row_options([]).mode_paths == {}
    assert node_settings(_values(mode_horizon_s=3.0, mode_step_s=0.1)).mode_output.steps == 30


def test_the_parameters_module_needs_no_rclpy():
    import subprocess
    import sys

    code = "import sys, cpt_predictor.ros.parameters; assert 'rclpy' not in sys.modules, 'rclpy imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_node_settings_name_what_is_wrong():
    from cpt_predictor.ros.parameters import node_settings

    with pytest.raises(ValueError, match="input_style must be one of"):
        node_settings(_values(input_style="udp"))
    with pytest.raises(ValueError, match="map_file is empty"):
        node_settings(_values(map_file=""))
    with pytest.raises(ValueError, match="mode_horizon_s / mode_step_s: mode horizon 2 s must be a whole number"):
        node_settings(_values(mode_horizon_s=2.0, mode_step_s=0.3))

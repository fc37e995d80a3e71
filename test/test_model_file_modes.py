"""The parameter file's optional ``modes`` section: loaded, validated, written back; old files still load."""

from __future__ import annotations

import dataclasses

import pytest
import yaml

from cpt_predictor.model.mode_parameters import DEFAULT_MODES, Provenance
from cpt_predictor.model.model_file import (
    ModelFileError,
    load_model,
    mode_parameters,
    model_to_dict,
    parse_model,
    save_model,
)


def test_a_file_without_modes_forecasts_with_the_shipped_fit():
    for path in ("config/cpt_params_paper.yaml",):
        model = load_model(path)
        assert model.modes is None and mode_parameters(model) == DEFAULT_MODES
        assert "modes" not in model_to_dict(model)


def test_the_modes_section_round_trips(tmp_path):
    model = load_model("config/cpt_params.yaml")
    modes = dataclasses.replace(DEFAULT_MODES, obstacle_s=3.5,
                                provenance=Provenance("FT", "2026-01-01", "cpt-predictor fit-modes", {"x": 1.0}))
    path = tmp_path / "m.yaml"
    save_model(dataclasses.replace(model, modes=modes), path)
    back = load_model(path)
    assert back.modes == modes and mode_parameters(back).obstacle_s == 3.5
    assert back.cpt == model.cpt and back.interaction == model.interaction  # the rest unchanged


@pytest.mark.parametrize(("edit", "message"), [
    (lambda m: m["yield"].update(jam_gap_m=-1.0), r"modes\.yield\.jam_gap_m = -1\.0 is outside its allowed range"),
    (lambda m: m["pass"].pop("max_accel"), r"missing key modes\.pass\.max_accel"),
    (lambda m: m["pass"].update(comfort_decel=1.0), r"unknown key modes\.pass\.comfort_decel"),
    (lambda m: m.update(release_headway_s="x"), r"modes\.release_headway_s = 'x' must be a finite number"),
    (lambda m: m.pop("provenance"), r"missing key modes\.provenance"),
])
def test_a_bad_modes_section_is_named(edit, message):
    model = dataclasses.replace(load_model("config/cpt_params.yaml"), modes=DEFAULT_MODES)
    doc = yaml.safe_load(yaml.safe_dump(model_to_dict(model)))
    edit(doc["modes"])
    with pytest.raises(ModelFileError, match=message):
        parse_model(doc)

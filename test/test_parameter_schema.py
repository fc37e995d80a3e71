"""Autoware's parameter conventions: config/cpt_predictor.param.yaml and schema/cpt_predictor.schema.json.

The file and the schema are generated from the declaration table (``cpt_predictor/ros/parameters.py``)
and kept equal to it here; the yaml is validated against the schema with jsonschema (draft-07), and
a few wrong files are refused by it.  No shipped file names a development or a machine path.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import jsonschema
import pytest
import yaml

from cpt_predictor.ros.parameters import BY_NAME, PARAMETERS, json_schema, parameter_file

ROOT = Path(__file__).resolve().parents[1]
PARAM_FILE = ROOT / "config" / "cpt_predictor.param.yaml"
SCHEMA_FILE = ROOT / "schema" / "cpt_predictor.schema.json"


def _schema() -> dict:
    return json.loads(SCHEMA_FILE.read_text())


def _params() -> dict:
    return yaml.safe_load(PARAM_FILE.read_text())


def test_the_shipped_files_are_the_declaration_table():
    assert PARAM_FILE.read_text() == parameter_file(), "regenerate config/cpt_predictor.param.yaml (see its header)"
    assert _schema() == json_schema(), "regenerate schema/cpt_predictor.schema.json (parameters.json_schema)"


def test_the_param_file_is_valid_under_the_schema_and_holds_every_default():
    doc = _params()
    jsonschema.Draft7Validator.check_schema(_schema())
    jsonschema.validate(doc, _schema(), cls=jsonschema.Draft7Validator)
    params = doc["/**"]["ros__parameters"]
    assert list(params) == [p.name for p in PARAMETERS]
    for name, value in params.items():
        default = BY_NAME[name].default
        assert value == (list(default) if isinstance(default, tuple) else default), name


def test_every_parameter_has_type_description_default_and_its_range():
    props = _schema()["definitions"]["cpt_predictor"]["properties"]
    assert set(props) == set(BY_NAME)
    for spec in PARAMETERS:
        prop = props[spec.name]
        assert prop["type"] in ("string", "number", "integer", "boolean", "array") and prop["description"]
        assert "default" in prop
        if spec.range is not None:
            assert (prop["minimum"], prop["maximum"]) == spec.range, spec.name
        if spec.choices:
            assert prop["enum"] == list(spec.choices)


@pytest.mark.parametrize(("name", "value"), [("history_s", 50.0), ("input_style", "lidar"), ("frame_quiet_ms", 2.5),
                                             ("publish_markers", "yes"), ("autoware_classes", ["CAR", "BOAT"]),
                                             ("no_such_parameter", 1)])
def test_the_schema_refuses_a_wrong_value(name, value):
    doc = copy.deepcopy(_params())
    doc["/**"]["ros__parameters"][name] = value
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, _schema(), cls=jsonschema.Draft7Validator)


def test_no_shipped_file_names_a_development_or_machine_path():
    shipped = [*sorted((ROOT / "config").glob("*")), *sorted((ROOT / "launch").glob("*")), SCHEMA_FILE,
               ROOT / "package.xml", ROOT / "setup.py"]
    bad = re.compile(r"\.\./shared|/work/|/home/|/tmp/|/root/|[A-Za-z]:\\\\")
    for path in shipped:
        hits = bad.findall(path.read_text())
        assert not hits, f"{path.relative_to(ROOT)} names {hits}"

"""The CPT parameter file: round trip, and a clear message for every kind of bad file."""

import copy
import shlex
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from cpt_predictor.commands.train import PATH_OPTIONS as TRAIN_PATH_OPTIONS
from cpt_predictor.model.decision import CptParameters, Weighting
from cpt_predictor.model.model_file import (
    ModelFile,
    ModelFileError,
    Provenance,
    UtilityModel,
    default_model_path,
    load_model,
    model_to_dict,
    paper_model_path,
    parse_model,
    save_model,
)
from cpt_predictor.model.portable_command import portable_command

SHIPPED = Path(__file__).resolve().parents[1] / "config" / "cpt_params.yaml"


def good_doc():
    return yaml.safe_load(SHIPPED.read_text())


def test_shipped_files_name_no_path_outside_the_repository():
    for path in (SHIPPED, paper_model_path()):
        command = load_model(path).provenance.command
        tokens = shlex.split(command)
        assert tokens[:2] == ["cpt-predictor", "train"], command
        for token in tokens:
            assert not token.startswith(("/", "..", "~")) and "/tmp" not in token and "shared/" not in token, token
        assert "interaction/maps/DR_USA_Roundabout_FT.osm" in tokens


def test_the_training_command_is_written_relative_to_the_data_set_and_the_checkout(tmp_path):
    data = tmp_path / "datasets" / "INTERACTION"
    (data / "maps").mkdir(parents=True)
    (data / "maps" / "M.osm").touch()
    tracks = data / "recorded_trackfiles" / "S"
    tracks.mkdir(parents=True)
    names = [f"vehicle_tracks_{i:03d}.csv" for i in (0, 1, 2, 3, 7)]
    for name in names:
        (tracks / name).touch()
    repo = tmp_path / "checkout"
    (repo / "config").mkdir(parents=True)
    track_args = [f"../datasets/INTERACTION/recorded_trackfiles/S/{name}" for name in names[:4]]
    track_args.append(str(tracks / names[4]))  # relative and absolute paths alike
    argv = ["train", "--map", str(data / "maps" / "M.osm"), "--tracks", *track_args,
            "--base", "config/cpt_params_paper.yaml", f"--out={tmp_path / 'elsewhere' / 'trained.yaml'}",
            "--plots", str(tmp_path / "p l o t s"), "--model", "paper", "--no-progress"]
    command = portable_command(argv, TRAIN_PATH_OPTIONS, [argv[2], *track_args], cwd=repo)
    assert command == (
        "cpt-predictor train --map INTERACTION/maps/M.osm --tracks "
        "INTERACTION/recorded_trackfiles/S/vehicle_tracks_{000..003}.csv "
        "INTERACTION/recorded_trackfiles/S/vehicle_tracks_007.csv "
        "--base config/cpt_params_paper.yaml --out=trained.yaml --plots 'p l o t s' --model paper --no-progress"
    )
    assert str(tmp_path) not in command
    bash = shutil.which("bash")
    if bash:  # the brace expansion gives the file list back
        echoed = subprocess.run([bash, "-c", "printf '%s\\n' " + command.split("--tracks ")[1].split(" --base")[0]],
                                capture_output=True, text=True, check=True).stdout.split()
        assert echoed == [f"INTERACTION/recorded_trackfiles/S/{name}" for name in names]
    # data inside the working directory (a simulated scenario in out/) stays relative to it, as typed
    sim = repo / "out" / "sim"
    sim.mkdir(parents=True)
    command = portable_command(["train", "--map", "out/sim/map.osm", "--tracks", "out/sim/vehicle_tracks_000.csv",
                                "--out", "out/p.yaml"], ("--map", "--tracks", "--out"),
                               ["out/sim/map.osm", "out/sim/vehicle_tracks_000.csv"], cwd=repo)
    assert command == ("cpt-predictor train --map out/sim/map.osm --tracks out/sim/vehicle_tracks_000.csv "
                       "--out out/p.yaml")


def test_shipped_file_loads_and_is_the_default():
    model = load_model(SHIPPED)
    assert default_model_path() == SHIPPED
    assert 0 < model.cpt.alpha <= 1 and 0 < model.cpt.gamma <= 1
    assert model.utility.features == ("speed", "acceleration", "jerk", "proximity")


def test_the_shipped_files_are_the_interactive_model_and_the_paper_preset():
    model = load_model(SHIPPED)
    assert model.kind == "interactive" and model.utility.outcomes == "interactive"
    assert model.interaction is not None and model.interaction.wait_weight <= 0
    paper = load_model(paper_model_path())
    assert paper.kind == "paper" and paper.interaction is None and paper.cpt.asc_yield == 0.0


def test_a_version_1_file_loads_as_the_paper_model(tmp_path):
    doc = model_to_dict(load_model(paper_model_path()))
    doc["version"] = 1
    for key in ("model",):
        del doc[key]
    del doc["cpt"]["asc_yield"]
    del doc["cpt"]["lapse"]
    for key in ("reaction_time_s", "lookahead_s"):
        del doc["utility"][key]
    path = tmp_path / "v1.yaml"
    path.write_text(yaml.safe_dump(doc))
    model = load_model(path)
    assert model.kind == "paper" and model.utility == load_model(paper_model_path()).utility
    doc["cpt"]["asc_yield"] = 1.0  # a version-2 key in a version-1 file is unknown there
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelFileError, match="unknown key cpt.asc_yield"):
        load_model(path)


def test_a_version_2_file_loads_with_the_keys_of_version_3_at_their_neutral_values(tmp_path):
    model = load_model(SHIPPED)
    doc = model_to_dict(replace(model, route=None))
    doc["version"] = 2
    del doc["cpt"]["lapse"], doc["route"], doc["interaction"]["belief"]["a_interacting"]
    del doc["interaction"]["target_zone"], doc["interaction"]["noise_stakes"], doc["interaction"]["inertia"]
    del doc["interaction"]["yield_ttc"], doc["interaction"]["yield_ttc_cap_s"]
    path = tmp_path / "v2.yaml"
    path.write_text(yaml.safe_dump(doc))
    old = load_model(path)
    assert old.cpt.lapse == 0.0 and old.route is None
    assert old.interaction.belief_a_interacting == 0.0 and old.interaction.target_zone == "line"
    assert old.interaction.noise_stakes == 0.0
    doc["interaction"]["noise_stakes"] = 0.5  # a version-3 key in a version-2 file is unknown there
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelFileError, match="unknown key interaction.noise_stakes"):
        load_model(path)


def test_a_version_3_file_loads_without_the_ttc_yield_constant(tmp_path):
    doc = model_to_dict(load_model(SHIPPED))
    doc["version"] = 3
    del doc["interaction"]["yield_ttc"], doc["interaction"]["yield_ttc_cap_s"]
    path = tmp_path / "v3.yaml"
    path.write_text(yaml.safe_dump(doc))
    old = load_model(path)
    assert old.interaction.yield_ttc == 0.0 and old.interaction.yield_ttc_cap_s == 10.0
    doc["interaction"]["yield_ttc"] = 1.0  # a version-4 key in a version-3 file is unknown there
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelFileError, match="unknown key interaction.yield_ttc"):
        load_model(path)


def test_version_3_keys_are_checked(tmp_path):
    doc = model_to_dict(load_model(SHIPPED))
    path = tmp_path / "m.yaml"
    for edit, message in [
        (lambda d: d["cpt"].update(lapse=0.7), r"cpt\.lapse = 0\.7 is outside its allowed range \[0, 0\.5\]"),
        (lambda d: d["interaction"].update(target_zone="road"), r"interaction\.target_zone = 'road' is outside"),
        (lambda d: d["interaction"].update(noise_stakes=-1.0), r"interaction\.noise_stakes = -1\.0 is outside"),
        (lambda d: d["interaction"].update(yield_ttc_cap_s=0.0), r"interaction\.yield_ttc_cap_s = 0\.0 is outside"),
        (lambda d: d["interaction"].update(yield_ttc="x"), r"interaction\.yield_ttc = 'x' must be a finite number"),
        (lambda d: d.update(route={"intercept": 1.0}), r"missing key route\.gap"),
    ]:
        bad = copy.deepcopy(doc)
        edit(bad)
        path.write_text(yaml.safe_dump(bad))
        with pytest.raises(ModelFileError, match=message):
            load_model(path)


def test_interactive_round_trip_and_its_keys_are_checked(tmp_path):
    model = load_model(SHIPPED)
    path = tmp_path / "m.yaml"
    save_model(model, path)
    assert load_model(path) == model
    for key, val, message in [
        ("interaction.wait_weight", 1.0, r"interaction\.wait_weight = 1\.0 is outside its allowed range"),
        ("interaction.headway_s", -1.0, r"interaction\.headway_s = -1\.0 is outside"),
        ("interaction.belief.gap", "x", r"interaction\.belief\.gap = 'x' must be a finite number"),
        ("utility.reaction_time_s", 9.0, r"utility\.reaction_time_s = 9\.0 is outside"),
        ("model", "lstm", r"model = 'lstm' is outside its allowed range"),
    ]:
        doc = good_doc()
        _set(doc, key, val)
        path.write_text(yaml.safe_dump(doc))
        with pytest.raises(ModelFileError, match=message):
            load_model(path)
    doc = good_doc()
    del doc["interaction"]
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelFileError, match="missing key interaction"):
        load_model(path)


def test_round_trip(tmp_path):
    model = ModelFile(
        cpt=CptParameters(alpha=0.8, beta=0.7, lam=2.25, gamma=0.61, delta=0.69, u0=-1.5, temperature=0.5,
                          weighting=Weighting.PAPER_EQ12),
        utility=UtilityModel(theta=(0.5, 1.5, 0.25, -2.0), scales=(4.0, 1.5, 3.0, 8.0), v_traffic=7.5,
                             horizon=40, dt=0.1, decel_max=5.0),
        provenance=Provenance(data="synthetic seed 3", date="2026-12-12", command="cpt-predictor train ...",
                              metrics={"log_loss": 0.31, "success_rate": 0.9}),
    )
    path = tmp_path / "m.yaml"
    save_model(model, path)
    assert load_model(path) == model
    assert model_to_dict(load_model(path)) == model_to_dict(model)


def _set(doc, dotted, val):
    keys = dotted.split(".")
    d = doc
    for k in keys[:-1]:
        d = d[int(k)] if isinstance(d, list) else d[k]
    last = keys[-1]
    if isinstance(d, list):
        d[int(last)] = val
    else:
        d[last] = val


@pytest.mark.parametrize(
    "key,val,message",
    [
        ("cpt.alpha", 0.0, r"cpt\.alpha = 0\.0 is outside its allowed range \(0, 1\]"),
        ("cpt.alpha", 1.2, r"cpt\.alpha = 1\.2 is outside its allowed range \(0, 1\]"),
        ("cpt.beta", -0.5, r"cpt\.beta = -0\.5 is outside its allowed range \(0, 1\]"),
        ("cpt.gamma", 1.0001, r"cpt\.gamma = 1\.0001 is outside"),
        ("cpt.delta", 0.0, r"cpt\.delta = 0\.0 is outside"),
        ("cpt.lambda", 0.9, r"cpt\.lambda = 0\.9 is outside its allowed range \[1, inf\)"),
        ("cpt.temperature", 0.0, r"cpt\.temperature = 0\.0 is outside its allowed range \(0, inf\)"),
        ("cpt.alpha", "high", r"cpt\.alpha = 'high' must be a finite number"),
        ("cpt.u0", float("nan"), r"cpt\.u0 = nan must be a finite number"),
        ("cpt.alpha", True, r"cpt\.alpha = True must be a finite number"),
        ("cpt.weighting", "eq12", r"cpt\.weighting = 'eq12' is outside its allowed range"),
        ("utility.horizon", 1, r"utility\.horizon = 1 is outside its allowed range"),
        ("utility.horizon", 2.5, r"utility\.horizon = 2\.5"),
        ("utility.dt", 0.0, r"utility\.dt = 0\.0 is outside its allowed range \(0, 1\] s"),
        ("utility.decel_max", -1.0, r"utility\.decel_max = -1\.0 is outside"),
        ("utility.v_traffic", -3.0, r"utility\.v_traffic = -3\.0 is outside"),
        ("utility.theta", [1.0, 2.0], r"utility\.theta = \[1\.0, 2\.0\] must be a list of 4 numbers"),
        ("utility.scales.2", 0.0, r"utility\.scales\.2 = 0\.0 is outside its allowed range \(0, inf\)"),
        ("utility.theta.1", float("inf"), r"utility\.theta\.1 = inf must be a finite number"),
        ("utility.features", ["speed", "comfort", "jerk", "proximity"], r"utility\.features = .* drawn from"),
        ("utility.features", ["speed", "speed", "jerk", "proximity"], r"names a feature twice"),
        ("schema", "something/else", r"schema = 'something/else', expected 'cpt_predictor/params'"),
        ("version", 5, r"version = 5 is not supported"),
        ("provenance.metrics", [1, 2], r"provenance\.metrics = \[1, 2\] must be a mapping"),
    ],
)
def test_rejects_bad_values_naming_key_value_and_range(tmp_path, key, val, message):
    doc = good_doc()
    _set(doc, key, val)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelFileError, match=message) as err:
        load_model(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("section,key", [("", "cpt"), ("cpt", "gamma"), ("utility", "theta"), ("provenance", "date")])
def test_rejects_missing_key(section, key):
    doc = good_doc()
    (doc[section] if section else doc).pop(key)
    with pytest.raises(ModelFileError, match=rf"missing key {section + '.' if section else ''}{key}\b"):
        parse_model(doc)


def test_rejects_unknown_key_so_typos_do_not_fall_back_to_defaults():
    doc = good_doc()
    doc["cpt"]["gama"] = 0.5
    with pytest.raises(ModelFileError, match=r"unknown key cpt\.gama"):
        parse_model(doc)


def test_rejects_unreadable_and_non_yaml_and_non_mapping(tmp_path):
    with pytest.raises(ModelFileError, match=r"nope\.yaml: cannot read"):
        load_model(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("cpt: [unclosed\n")
    with pytest.raises(ModelFileError, match=r"not valid YAML"):
        load_model(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(ModelFileError, match=r"must be a mapping, got list"):
        load_model(bad)
    bad.write_text("")
    with pytest.raises(ModelFileError, match=r"must be a mapping, got NoneType"):
        load_model(bad)


def test_safe_load_refuses_python_objects(tmp_path):
    bad = tmp_path / "evil.yaml"
    bad.write_text("!!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(ModelFileError, match="not valid YAML"):
        load_model(bad)


def test_save_refuses_invalid_model(tmp_path):
    model = load_model(SHIPPED)
    bad = copy.deepcopy(model_to_dict(model))
    bad["cpt"]["alpha"] = 2.0
    with pytest.raises(ModelFileError):
        parse_model(bad)
    broken = ModelFile(cpt=CptParameters(alpha=2.0), utility=model.utility, provenance=model.provenance)
    with pytest.raises(ModelFileError, match="cpt.alpha"):
        save_model(broken, tmp_path / "x.yaml")
    assert not (tmp_path / "x.yaml").exists()

"""The launch files, run by ROS 2's launch library (vendored ``launch`` / ``launch_ros``, Jazzy).

``ros2 launch`` is not available here (it needs ``ros2cli``); ``cpt-predictor launch`` does what it
does: one ``LaunchService`` that includes the file with ``name:=value`` arguments.  The package is
found as an installed ROS package would be: ``scripts/bootstrap.sh`` links it into the venv's ament
prefix (``share/cpt_predictor/{config,launch}``, ``lib/cpt_predictor/cpt_predictor_node``), so
``$(find-pkg-share cpt_predictor)`` and ``<node pkg="cpt_predictor">`` resolve; the colcon build's
layout is checked by ``test_package.py``.

* the XML file, with its default ``param_path``, the map as argument and its default remaps, starts a
  node that predicts a replayed synthetic roundabout with the numbers of ``cpt-predictor predict``;
* the ``.launch.py`` twin declares the same arguments with the same defaults (and those are
  :data:`cpt_predictor.formats.topics.DEFAULT_TOPICS`); through it, an empty map gives one clear error
  line; without a map the launch library itself names the missing argument.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from node_support import CLI_EXE, Processes, claim_domain, domain_env, run_cli

pytest.importorskip("launch", reason="the launch library is not installed (scripts/bootstrap.sh installs it)")
pytest.importorskip("launch_ros.actions", reason="launch_ros needs composition_interfaces (scripts/bootstrap.sh "
                    "builds it; scripts/ros_env.sh puts it on the paths)")

from cpt_predictor.formats.prediction_document import FLOAT_FIELDS
from cpt_predictor.formats.topics import DEFAULT_TOPICS

pytestmark = pytest.mark.timeout(240)

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch"
SEED, DURATION_S = 7, 40
TOL = 1e-7


def _arguments(name: str) -> dict[str, str | None]:
    """The launch file's declared arguments -> their default, performed (None: required)."""
    from launch.launch_description_sources import AnyLaunchDescriptionSource
    from launch.utilities import perform_substitutions

    import launch

    context = launch.LaunchContext()
    desc = AnyLaunchDescriptionSource(str(LAUNCH / name)).try_get_launch_description_without_context()
    return {a.name: None if a.default_value is None else perform_substitutions(context, a.default_value)
            for a in desc.get_launch_arguments()}


def test_the_xml_and_python_launch_files_declare_the_same_arguments_and_the_topic_table():
    xml, py = _arguments("cpt_predictor.launch.xml"), _arguments("cpt_predictor.launch.py")
    assert xml == py
    assert xml["map_file"] is None, "the map is a required argument"
    assert Path(xml["param_path"]).resolve() == (ROOT / "config" / "cpt_predictor.param.yaml").resolve()
    assert {f"~/{k}": v for k, v in xml.items() if k.split("/")[0] in ("input", "output", "debug")} == DEFAULT_TOPICS
    assert xml["use_sim_time"] == "false"


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    d = tmp_path_factory.mktemp("launch")
    _, env = domain_env()
    run_cli("simulate", "--out", str(d), "--seed", str(SEED), "--duration", str(DURATION_S), env=env)
    tracks = d / "vehicle_tracks_000.csv"
    run_cli("predict", "--map", str(d / "map.osm"), "--tracks", str(tracks), "--out", str(d / "predict.csv"), env=env)
    run_cli("bag", "--tracks", str(tracks), "--out", str(d / "bag"), env=env)
    with open(d / "predict.csv") as f:
        offline = {(int(r["timestamp_ms"]), r["target_id"], r["interacting_id"]): {c: float(r[c]) for c in FLOAT_FIELDS}
                   for r in csv.DictReader(f)}
    assert len(offline) > 20, "the scenario must have pairs"
    return {"dir": d, "offline": offline}


def _stop_group(proc: subprocess.Popen, grace_s: float = 20.0) -> None:
    """SIGINT the launch service's process group (it shuts its node down), SIGKILL what is left after ``grace_s``.

    The launch service's children are not ours: killing the service alone (as ``Processes.kill_all`` does
    after 5 s) left its node running, orphaned, for the rest of the suite.
    """
    try:
        os.killpg(proc.pid, signal.SIGINT)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.2)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def test_the_node_started_by_the_xml_launch_file_predicts_like_predict(tmp_path, scenario):
    probe, env = claim_domain()
    procs = Processes(tmp_path, env)
    out, err = open(tmp_path / "launch.out", "w"), open(tmp_path / "launch.err", "w")
    argv = [*CLI_EXE, "launch", "cpt_predictor.launch.xml", f"map_file:={scenario['dir'] / 'map.osm'}"]
    launch = subprocess.Popen(argv, stdout=out, stderr=err, text=True, env=env, cwd=ROOT, start_new_session=True)
    out.close()
    err.close()
    procs.procs["launch"] = launch
    try:
        probe.subscribe_predictions()
        probe.spin_until(lambda: probe.diag_int("predictions_subscribers") >= 1, 60,
                         "the launched node on /diagnostics, matched to our subscriber", lambda: procs.alive("launch"))
        assert probe.diag["input_topics"] == "1" and probe.diag["model_file"].endswith("cpt_params.yaml")
        replay = procs.start("replay", [*CLI_EXE, "replay", str(scenario["dir"] / "bag"), "--rate", "4",
                                        "--wait-subscribers", "20"])
        assert probe.wait_process(replay, 120, "replay") == 0, procs.output("replay")[1][-2000:]
        last = max(t for t, _, _ in scenario["offline"])
        probe.spin_until(lambda: any(round(d["stamp"] * 1000) >= last for d in probe.docs), 30,
                         "the document of the last pair-frame", lambda: procs.alive("launch"))
        online = {(p["timestamp_ms"], str(p["target_id"]), str(p["interacting_id"])): p
                  for d in probe.docs for p in d["pairs"]}
        # the shipped parameters keep the overload rule (max_frame_lag_ms 300): on a loaded machine the node,
        # fed at 4x, may skip frames, whole and counted in its diagnostics (docs/faults.md), never drop pairs
        skipped = {t for t, _, _ in set(scenario["offline"]) - set(online)}
        assert not skipped & {t for t, _, _ in online}, "a frame's pairs were published in part"
        try:
            probe.spin_until(lambda: probe.diag_int("frames_skipped") >= len(skipped), 15,
                             f"frames_skipped >= the {len(skipped)} frames without a document")
        except AssertionError as exc:  # say who lost them: the node's input queue, its output, or the transport
            counts = {k: probe.diag.get(k) for k in ("frames_processed", "frames_skipped", "predictions_published",
                                                      "input_lost", "pending_frames")}
            raise AssertionError(f"{exc}; missing frames {sorted(skipped)[:10]}; {len(probe.docs)} documents "
                                 f"received; node diagnostics {counts}") from None
    finally:
        _stop_group(launch)
        procs.kill_all()
        probe.close()
    assert set(online) <= set(scenario["offline"])
    assert len(skipped) <= 0.5 * len({t for t, _, _ in scenario["offline"]}), "most frames must be predicted"
    for key, want in scenario["offline"].items():
        if key[0] in skipped:
            continue
        for f in FLOAT_FIELDS:
            got = online[key][f]
            if got is None:
                assert not math.isfinite(want[f]), (key, f)
            else:
                assert abs(got - want[f]) <= TOL * max(1.0, abs(want[f])), (key, f, got, want[f])
    out, err = procs.output("launch")
    assert "conflict zones from" in out + err  # the node's start line, through the launch log


def _launch(tmp_path, name, *arguments) -> tuple[int, str]:
    _, env = domain_env()
    procs = Processes(tmp_path, env)
    try:
        proc = procs.start("launch", [*CLI_EXE, "launch", name, *arguments])
        code = procs.wait("launch", 90)
    finally:
        procs.kill_all()
    out, err = procs.output("launch")
    return code if code is not None else proc.returncode, out + err


def test_an_empty_map_through_the_python_twin_gives_one_clear_error(tmp_path):
    code, text = _launch(tmp_path, "cpt_predictor.launch.py", "map_file:=")
    errors = [line for line in text.splitlines() if "cpt_predictor_node: error:" in line]
    assert len(errors) == 1, text[-3000:]
    assert "map_file is empty" in errors[0] and "Traceback" not in text
    assert "process has died" in text and "exit code 1" in text, text[-2000:]  # launch reports the node's exit


def test_without_a_map_the_launch_library_names_the_missing_argument(tmp_path):
    code, text = _launch(tmp_path, "cpt_predictor.launch.xml")
    assert code != 0
    assert "map_file" in text and "missing" in text.lower(), text[-2000:]
    assert "cpt_predictor_node: error" not in text  # refused before any node starts


def test_the_launch_command_finds_files_by_name_and_refuses_bad_arguments():
    from cpt_predictor.commands.launch import launch_file, parsed_arguments

    assert launch_file("cpt_predictor.launch.xml").resolve() == (LAUNCH / "cpt_predictor.launch.xml").resolve()
    with pytest.raises(FileNotFoundError, match="no launch file"):
        launch_file("nope.launch.xml")
    assert parsed_arguments(["a:=1", "b:="]) == [("a", "1"), ("b", "")]
    with pytest.raises(ValueError, match="name:=value"):
        parsed_arguments(["map_file=x"])
    assert os.path.basename(str(launch_file("cpt_predictor.launch.py"))) == "cpt_predictor.launch.py"

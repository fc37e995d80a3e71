"""``cpt-predictor simulate``: files, summary, model choice, errors."""

from __future__ import annotations

import pytest

pytest.importorskip("lanelet2")

from cpt_predictor.cli import main
from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.simulate.scenario import read_decisions


def test_simulate_writes_map_tracks_decisions_and_summary(tmp_path, capsys):
    out = tmp_path / "scenario"
    rc = main(["simulate", "--out", str(out), "--duration", "120", "--seed", "4", "--decision", "ttc"])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["decisions.csv", "map.osm", "vehicle_tracks_000.csv"]
    text = capsys.readouterr().out
    tracks = read_tracks(out / "vehicle_tracks_000.csv")
    decisions = read_decisions(out / "decisions.csv")
    n_vehicles = tracks.track_ids().size
    assert f"vehicles: {n_vehicles} " in text
    assert f"pairs: {len(decisions)} " in text
    sampled = [d for d in decisions if d.kind == "sampled"]
    n_pass = sum(d.decision == "pass" for d in sampled)
    assert f"sampled: {len(sampled)} (pass {n_pass}, yield {len(sampled) - n_pass})" in text
    assert "TTC rule" in text


def test_simulate_merge_kind_and_rates(tmp_path, capsys):
    out = tmp_path / "merge"
    rc = main(["simulate", "--out", str(out), "--kind", "merge", "--duration", "60", "--decision", "ttc",
               "--rate", "0.1", "--priority-rate", "0.2", "--max-vehicles", "9"])  # fmt: skip
    assert rc == 0
    assert read_tracks(out / "vehicle_tracks_000.csv").track_ids().size == 9
    assert "of a merge" in capsys.readouterr().out


def test_simulate_with_the_cpt_model_file(tmp_path, capsys):
    pytest.importorskip("cpt_predictor.utility")
    out = tmp_path / "cpt"
    rc = main(["simulate", "--out", str(out), "--duration", "60", "--seed", "1"])
    assert rc == 0
    assert "CPT model from" in capsys.readouterr().out
    for d in read_decisions(out / "decisions.csv"):
        assert 0.0 <= d.p_pass <= 1.0


def test_simulate_errors_are_one_line(tmp_path, capsys):
    rc = main(["simulate", "--out", str(tmp_path / "x"), "--model", str(tmp_path / "missing.yaml")])
    assert rc == 1
    err = capsys.readouterr().err
    assert "missing.yaml" in err and "Traceback" not in err
    rc = main(["simulate", "--out", str(tmp_path / "x"), "--decision", "ttc", "--model", "p.yaml"])
    assert rc == 1
    assert "--model is only used with --decision cpt" in capsys.readouterr().err
    rc = main(["simulate", "--out", str(tmp_path / "x"), "--decision", "ttc", "--duration", "-5"])
    assert rc == 1
    assert "duration_s" in capsys.readouterr().err

"""``predict --ego-id``: the contract's columns unchanged, the conditional P(pass) on the AV's pairs."""

from __future__ import annotations

import csv
import math
from collections import Counter

import pytest
from node_support import domain_env, run_cli


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    d = tmp_path_factory.mktemp("predict_ego")
    _, env = domain_env()
    run_cli("simulate", "--out", str(d), "--seed", "7", "--duration", "40", env=env)
    run_cli("predict", "--map", str(d / "map.osm"), "--tracks", str(d / "vehicle_tracks_000.csv"),
            "--out", str(d / "plain.csv"), "--workers", "1", env=env)
    return d, env


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_ego_id_adds_the_conditionals_on_its_pairs_only(sim):
    d, env = sim
    plain = _rows(d / "plain.csv")
    assert plain, "the scenario must have pairs"
    ego = Counter(r["interacting_id"] for r in plain).most_common(1)[0][0]
    run_cli("predict", "--map", str(d / "map.osm"), "--tracks", str(d / "vehicle_tracks_000.csv"),
            "--out", str(d / "ego.csv"), "--workers", "1", "--ego-id", ego, env=env)
    rows = _rows(d / "ego.csv")
    assert [{k: r[k] for k in plain[0]} for r in rows] == plain  # the contract's columns, unchanged
    for r in rows:
        yields, continues = float(r["p_pass_if_ego_yields"]), float(r["p_pass_if_ego_continues"])
        if r["interacting_id"] == ego:
            assert 0.0 <= continues <= 1.0 and 0.0 <= yields <= 1.0
        else:
            assert math.isnan(yields) and math.isnan(continues)
    assert any(r["interacting_id"] == ego for r in rows)

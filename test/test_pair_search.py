"""The frame's pair search with arrays (issue 20): the same pairs, order and windows as trying zone by zone.

``Predictor.pairs_at`` finds every zone's candidates at once and keeps the best zone per (target,
interacting) pair with one sort; the reference here is the loop it replaced (each zone's targets against
its interacting vehicles, a dict of the best so far).  The route cues of all of a frame's pairs come from
one call over the zones' exit tables, row by row the numbers of one table's ``route_features``.
"""

from __future__ import annotations

import numpy as np
import pytest

from cpt_predictor.online.predictor import ObjectState, Predictor, PredictorConfig, ZonePaths
from cpt_predictor.scene.reference_path import ReferencePath
from cpt_predictor.scene.routes import exit_from_polyline, exit_set, exit_tables, route_features, route_features_of_rows


class LineTracker:
    """On the path when within 3 m of the line y = ``y0`` heading +x; s = x - 50, d = y - y0."""

    def __init__(self, y0: float) -> None:
        self.y0 = y0

    def update(self, ids, xy, heading):
        d = xy[:, 1] - self.y0
        on = (np.abs(d) < 3.0) & (np.abs(heading) < 0.5)
        return on, xy[:, 0] - 50.0, d

    def forget(self, object_id):
        pass

    def reset(self):
        pass


RING = ReferencePath(np.column_stack([np.linspace(0.0, 100.0, 101), np.zeros(101)]), s_origin=50.0)
EXITS = (exit_from_polyline(RING, np.column_stack([np.linspace(30.0, 45.0, 16), -np.linspace(0.0, 8.0, 16)])),
         exit_from_polyline(RING, np.column_stack([np.linspace(40.0, 55.0, 16), np.linspace(0.0, 6.0, 16)])))


def make_predictor() -> Predictor:
    """Three trackers shared by six zones at different conflict points (offsets), some with exits."""
    trackers = {"a": LineTracker(0.0), "b": LineTracker(10.0), "c": LineTracker(20.0)}
    zones = [ZonePaths("z0", "a", "b", -2.0, 0.0, 0.0, EXITS),
             ZonePaths("z1", "a", "c", float("nan"), 4.0, -3.0, EXITS[:1]),
             ZonePaths("z2", "b", "a", -1.0, 0.0, 6.0),
             ZonePaths("z3", "c", "b", -2.0, -5.0, 2.5, EXITS[1:]),
             ZonePaths("z4", "a", "b", -2.0, 0.0, 0.0),  # z0's paths again: a tie broken by zone order
             ZonePaths("z5", "a", "b", -2.0, 0.0, -4.0)]  # z0's, I's conflict point earlier: ranked by I
    return Predictor(zones, trackers, PredictorConfig(max_target_dist_m=30.0, max_interacting_dist_m=40.0))


def reference_pairs(pred: Predictor, t_ms: int) -> tuple[list[tuple], dict[str, np.ndarray]]:
    """The pair search as it was (zone by zone, a dict of the best pair so far): keys and windows."""
    cfg = pred.config

    def candidates(key, offset, max_dist):
        members = pred._on_path.get(key) or {}
        found = []
        for oid in sorted(members):
            tr = members[oid]
            if not (-max_dist <= tr.s[key][-1] - offset < 0.0):
                continue
            w = pred._window(tr, key, t_ms)
            if w is not None and -max_dist <= w[0][-1] - offset < 0.0:
                found.append((oid, ([v - offset for v in w[0]], w[1], w[2])))
        return found

    best: dict[tuple[str, str], tuple] = {}
    for z, zone in enumerate(pred.zones):
        targets = candidates(zone.merging_key, zone.merging_offset, cfg.max_target_dist_m)
        others = (candidates(zone.circulating_key, zone.circulating_offset, cfg.max_interacting_dist_m)
                  if targets else [])
        for tid, (sT, vT, _) in targets:
            for iid, (sI, vI, dI) in others:
                if iid == tid:
                    continue
                rank = (-sT[-1], -sI[-1])
                held = best.get((tid, iid))
                if held is None or rank < held[0]:
                    best[(tid, iid)] = (rank, z, sT, vT, sI, vI, dI)
    keys = [(pred.zones[v[1]].zone_id, tid, iid) for (tid, iid), v in best.items()]
    cols = {}
    if best:
        for k, name in enumerate(("s_T", "v_T", "s_I", "v_I", "d_I"), start=2):
            cols[name] = np.array([v[k] for v in best.values()], dtype=float)
        cols["zone"] = np.array([v[1] for v in best.values()])
    return keys, cols


@pytest.mark.parametrize("seed", range(6))
def test_the_array_search_finds_the_pairs_of_the_zone_by_zone_loop(seed):
    rng = np.random.default_rng(seed)
    pred = make_predictor()
    lanes = np.array([0.0, 10.0, 20.0])
    n_obj = 14
    x0 = rng.uniform(0.0, 60.0, n_obj)
    v = rng.uniform(2.0, 12.0, n_obj)
    lane = rng.integers(0, 3, n_obj)
    x0[:2] = 40.0  # two objects at the same place: equal ranks
    v[:2] = 8.0
    pairs_seen = 0
    for k in range(40):
        t = 100 * k
        states = []
        for i in range(n_obj):
            if rng.random() < 0.03:
                continue  # a missed sample: an incomplete window for a while
            drift = 0.5 * np.sin(0.3 * k + i)
            lane[i] = lane[i] if rng.random() > 0.01 else rng.integers(0, 3)  # a lane change ends a run
            states.append(ObjectState(f"o{i}", t, x0[i] + v[i] * 0.1 * k, lanes[lane[i]] + drift, 0.0, v[i]))
        res = pred.step(t, states)
        keys, cols = reference_pairs(pred, t)
        assert [(kk.zone_id, kk.target_id, kk.interacting_id) for kk in res.keys] == keys
        if not keys:
            assert res.windows is None
            continue
        pairs_seen += len(keys)
        w = res.windows
        for name in ("s_T", "v_T", "s_I", "v_I"):
            assert getattr(w, name).tobytes() == cols[name].tobytes(), name
        route = route_features_of_rows(pred._exit_tables, cols["zone"], cols["s_I"], cols["d_I"], cols["v_I"])
        assert w.exit_gap.tobytes() == route.gap.tobytes()
        assert w.stop_line_s.tobytes() == pred._stop_lines[cols["zone"]].tobytes()
    assert pairs_seen > 100  # the scenes do pair up


def test_route_cues_of_mixed_rows_are_each_tables_own():
    rng = np.random.default_rng(4)
    tables = [exit_set(EXITS), exit_set(()), exit_set(EXITS[:1]), exit_set(EXITS[1:])]
    many = exit_tables(tables)
    for _ in range(200):
        B, W = int(rng.integers(1, 30)), int(rng.choice([1, 3, 10]))
        s = rng.uniform(-45.0, 5.0, (B, 1)) + np.cumsum(rng.uniform(0.0, 1.0, (B, W)), axis=1)
        d = rng.normal(0.0, 2.0, (B, W))
        d[rng.random((B, W)) < 0.1] = np.nan
        v = rng.uniform(0.0, 10.0, (B, W))
        which = rng.integers(0, len(tables), B)
        mixed = route_features_of_rows(many, which, s, d, v)
        for z in np.unique(which):
            rows = np.flatnonzero(which == z)
            own = route_features(tables[z], s[rows], d[rows], v[rows])
            for name in ("gap", "outward", "heading", "between", "speed"):
                assert getattr(mixed, name)[rows].tobytes() == getattr(own, name).tobytes(), name
            if not len(tables[z]):  # no exits: no cue, +0.0 (not -0.0)
                assert not np.signbit(mixed.outward[rows]).any() and not np.signbit(mixed.heading[rows]).any()

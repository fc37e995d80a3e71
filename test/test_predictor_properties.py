"""Property tests of the message -> prediction path without ROS: random object states never raise.

The node's per-frame core is ``predictor_for_zones(scene.zones).step`` then ``predict_windows``;
hypothesis feeds it random frames (finite and non-finite values, duplicate and backwards stamps,
random ids, objects on and off the reference paths) and checks every published probability is a
finite number in [0, 1].  The scene is the simulator's small roundabout, built once per module.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from node_support import CLI_EXE
from ros_tools_support import ROOT

from cpt_predictor.model.model_file import default_model_path, load_model
from cpt_predictor.online.predictor import ObjectState, Predictor
from cpt_predictor.online.scene_predictor import BatchPathTracker, predictor_for_zones
from cpt_predictor.pair.pair_model import predict_windows
from cpt_predictor.scene.assignment import AssignmentParams
from cpt_predictor.scene.conflicts import ROLES
from cpt_predictor.scene.scene import Scene

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("props")
    subprocess.run([*CLI_EXE, "simulate", "--out", str(d), "--seed", "3", "--duration", "2"], check=True,
                   capture_output=True, timeout=60, cwd=ROOT)
    return Scene.from_map(d / "map.osm")


@pytest.fixture(scope="module")
def model():
    return load_model(default_model_path())


any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
#: Mostly plausible values (so pairs form), sometimes anything.
coord = st.one_of(st.floats(-70, 70), any_float)
#: (role, s, v) on one of the zone paths: objects that really pair up.
on_path = st.tuples(st.integers(0, 3), st.sampled_from(ROLES), st.floats(-55, 10),
                    st.floats(0, 15))
obj = st.tuples(st.integers(0, 7), st.one_of(on_path, st.tuples(coord, coord, any_float, any_float)))
#: Stamp steps (ms): mostly 100, sometimes duplicates, backward jumps, forward jumps.
step = st.one_of(st.just(100), st.sampled_from([0, -100, -5000, 50, 2000, 10_000]))
frames = st.lists(st.tuples(step, st.lists(obj, max_size=6)), min_size=1, max_size=30)


def _state(scene: Scene, oid: int, spec: tuple, t_ms: int) -> ObjectState:
    if isinstance(spec[0], int) and len(spec) == 4 and isinstance(spec[1], str):
        zi, role, s, v = spec
        path = scene.zones[zi].path(role)
        x, y = path.point_at(s)
        return ObjectState(str(oid), t_ms, float(x), float(y), float(path.heading_at(s)), v)
    x, y, heading, speed = spec
    return ObjectState(str(oid), t_ms, x, y, heading, speed)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(frames=frames, t0=st.integers(0, 10**9))
def test_random_frames_never_raise_and_probabilities_stay_in_unit_interval(scene, model, frames, t0):
    predictor = predictor_for_zones(scene.zones)
    t = t0
    for dt, objs in frames:
        t = max(0, t + dt)
        states = [_state(scene, oid, spec, t) for oid, spec in objs]
        res = predictor.step(t, states)
        assert all(n >= 0 for n in res.rejected.values())
        if res.windows is None:
            assert res.keys == []
            continue
        pred = predict_windows(res.windows, model)
        assert len(pred) == len(res.keys)
        p = np.asarray(pred.p_pass, dtype=float)
        # every pair the predictor returns has a finite probability in [0, 1] (unusable ones are absent)
        assert np.isfinite(p).all() and ((p >= 0.0) & (p <= 1.0)).all(), p


noise = st.lists(st.tuples(st.integers(0, 7), st.tuples(coord, coord, any_float, any_float)), max_size=5)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(noise_frames=st.lists(noise, min_size=15, max_size=15), zi=st.integers(0, 3))
def test_a_valid_pair_is_predicted_whatever_noise_comes_with_it(scene, model, noise_frames, zi):
    """A target and an interacting vehicle on one zone's paths, random (also non-finite) objects beside them."""
    predictor = predictor_for_zones(scene.zones)
    zone = scene.zones[zi]
    for k, extra in enumerate(noise_frames):
        t = 50_000 + 100 * k
        pair = [_state(scene, "a", (zi, "merging", -30.0 + 0.5 * k, 5.0), t),
                _state(scene, "b", (zi, "circulating", -50.0 + 0.8 * k, 8.0), t)]
        res = predictor.step(t, [*pair, *(_state(scene, oid, spec, t) for oid, spec in extra)])
        keys = {(key.zone_id, key.target_id, key.interacting_id) for key in res.keys}
        assert ((zone.id, "a", "b") in keys) == (k >= 9), (k, keys)
        if res.windows is not None:
            p = np.asarray(predict_windows(res.windows, model).p_pass, dtype=float)
            assert np.isfinite(p).all() and ((p >= 0.0) & (p <= 1.0)).all(), p


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(frames=frames, t0=st.integers(0, 10**9), unbounded=st.booleans())
def test_path_group_gives_the_windows_of_trackers_updated_one_by_one(scene, frames, t0, unbounded):
    """The node's trackers run as one PathGroup; each tracker on its own must give bit-identical frames.

    Both run in this process on one CPU: bit identity of two code paths on one machine, not a claim
    across machines."""
    grouped = predictor_for_zones(scene.zones, assignment=AssignmentParams(search_radius=np.inf) if unbounded else None)
    assert grouped._groups, "predictor_for_zones groups its trackers"
    alone = Predictor(grouped.zones, {k: BatchPathTracker(t.path, t.params) for k, t in grouped.trackers.items()},
                      grouped.config)
    assert not alone._groups
    t = t0
    for dt, objs in frames:
        t = max(0, t + dt)
        states = [_state(scene, oid, spec, t) for oid, spec in objs]
        a, b = grouped.step(t, states), alone.step(t, states)
        assert a.keys == b.keys and a.rejected == b.rejected
        if a.windows is not None:
            for name in ("s_T", "v_T", "s_I", "v_I", "stop_line_s"):
                assert getattr(a.windows, name).tobytes() == getattr(b.windows, name).tobytes(), name
        assert {k: tr.on for k, tr in grouped.trackers.items()} == {k: tr.on for k, tr in alone.trackers.items()}
        assert {o: {k: list(r) for k, r in tr.s.items()} for o, tr in grouped.tracks.items()} == \
            {o: {k: list(r) for k, r in tr.s.items()} for o, tr in alone.tracks.items()}

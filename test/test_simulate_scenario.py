"""The scenario generator: determinism, valid INTERACTION files, physics, decisions and their outcomes."""

from __future__ import annotations

import filecmp
import math

import numpy as np
import pytest

pytest.importorskip("lanelet2")

from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.simulate import drivers
from cpt_predictor.simulate.drivers import PairWindow, ttc_rule_prob_pass_window
from cpt_predictor.simulate.scenario import (
    DECISION_COLUMNS,
    MAX_DECEL,
    ScenarioConfig,
    read_decisions,
    simulate_scenario,
    write_scenario,
)


@pytest.fixture(scope="module")
def roundabout_run(tmp_path_factory):
    result = simulate_scenario(ScenarioConfig(kind="roundabout", duration_s=300.0, seed=3))
    out = tmp_path_factory.mktemp("rb")
    return result, write_scenario(result, out)


@pytest.fixture(scope="module")
def merge_run(tmp_path_factory):
    result = simulate_scenario(ScenarioConfig(kind="merge", duration_s=300.0, seed=3))
    out = tmp_path_factory.mktemp("mg")
    return result, write_scenario(result, out)


@pytest.fixture(scope="module", params=["roundabout", "merge"])
def run(request, roundabout_run, merge_run):
    return roundabout_run if request.param == "roundabout" else merge_run


# --- determinism ------------------------------------------------------------------------------


def test_same_seed_same_files(tmp_path):
    # Byte identity of two runs in one process: same inputs, seed, CPU and libraries, so the same floating
    # point operations in the same order. It holds on any one machine, not across CPUs (docs/reproducibility.md).
    cfg = ScenarioConfig(duration_s=120.0, seed=7)
    a = write_scenario(simulate_scenario(cfg), tmp_path / "a")
    b = write_scenario(simulate_scenario(cfg), tmp_path / "b")
    for key in ("map", "tracks", "decisions"):
        assert filecmp.cmp(a[key], b[key], shallow=False), f"{key} differs between two runs with one seed"
    c = write_scenario(simulate_scenario(ScenarioConfig(duration_s=120.0, seed=8)), tmp_path / "c")
    assert not filecmp.cmp(a["tracks"], c["tracks"], shallow=False)


# --- the track file ---------------------------------------------------------------------------


def test_track_file_is_valid_interaction_format(run):
    result, files = run
    tr = read_tracks(files["tracks"])
    assert len(tr) == len(result.tracks) > 10000
    assert set(np.unique(tr.agent_type)) == {"car"}
    assert tr.frame_id.min() >= 1
    np.testing.assert_array_equal(tr.timestamp_ms, 100 * tr.frame_id)
    ids = tr.track_ids()
    np.testing.assert_array_equal(ids, np.arange(1, ids.size + 1))
    for _, t in tr.iter_tracks():
        assert np.all(np.diff(t.frame_id) == 1), "a track skips frames"
        assert np.unique(t.length).size == 1 and np.unique(t.width).size == 1
    assert 4.0 <= tr.length.min() and tr.length.max() <= 5.0
    assert 1.6 <= tr.width.min() and tr.width.max() <= 2.0
    assert np.all(np.abs(tr.psi_rad) <= math.pi + 5e-4)  # (-pi, pi], written with 3 decimals


def _centerline_points(smap) -> np.ndarray:
    pts = []
    for ll in smap.lanelet_map.laneletLayer:
        c = np.array([(p.x, p.y) for p in ll.centerline])
        # dense samples along each centerline
        seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        t = np.arange(0.0, s[-1], 0.05)
        pts.append(np.column_stack([np.interp(t, s, c[:, 0]), np.interp(t, s, c[:, 1])]))
    return np.concatenate(pts)


def test_positions_follow_lanelet_centerlines_and_headings_match_motion(run):
    from scipy.spatial import cKDTree

    result, _ = run
    tr = result.tracks
    tree = cKDTree(_centerline_points(result.synthetic_map))
    dist, _ = tree.query(np.column_stack([tr.x, tr.y]))
    assert dist.max() < 0.05, f"a position is {dist.max():.3f} m off every centerline"
    # velocity = speed along the heading; the heading is the direction of motion
    same = tr.track_id[1:] == tr.track_id[:-1]
    dx, dy = np.diff(tr.x)[same], np.diff(tr.y)[same]
    moving = np.hypot(dx, dy) > 0.3
    motion = np.arctan2(dy[moving], dx[moving])
    psi = tr.psi_rad[:-1][same][moving]
    err = np.abs(np.angle(np.exp(1j * (motion - psi))))
    assert np.degrees(err).max() < 10.0
    vel_dir = np.arctan2(tr.vy, tr.vx)
    fast = np.hypot(tr.vx, tr.vy) > 0.1
    assert np.abs(np.angle(np.exp(1j * (vel_dir - tr.psi_rad))))[fast].max() < 1e-9


def test_speeds_and_accelerations_are_plausible(run):
    result, _ = run
    tr = result.tracks
    cfg = result.config
    speed = np.hypot(tr.vx, tr.vy)
    assert speed.min() >= 0.0 and speed.max() <= cfg.speed_max + 0.5
    same = tr.track_id[1:] == tr.track_id[:-1]
    acc = np.diff(speed)[same] / 0.1
    # drivers accelerate at <= 2 m/s^2; braking stays comfortable-to-firm (the hard limit MAX_DECEL is never needed)
    assert acc.max() <= 2.0 + 1e-6
    assert acc.min() >= -4.5, f"a driver braked at {acc.min():.2f} m/s^2"
    assert MAX_DECEL > 4.5
    # displacement between samples agrees with the mean speed (positions integrate the speeds)
    step = np.hypot(np.diff(tr.x), np.diff(tr.y))[same]
    mean_v = 0.5 * (speed[1:] + speed[:-1])[same]
    assert np.abs(step - mean_v * 0.1).max() < 0.05


def _corners(x, y, psi, length, width) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    f = np.stack([c, s], axis=-1)
    left = np.stack([-s, c], axis=-1)
    ctr = np.stack([x, y], axis=-1)
    out = []
    for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
        out.append(ctr + (a * length / 2)[:, None] * f + (b * width / 2)[:, None] * left)
    return np.stack(out, axis=1)  # (n, 4, 2)


def _overlap(ca: np.ndarray, cb: np.ndarray) -> np.ndarray:
    """Separating-axis test for pairs of rectangles (n, 4, 2) each; True where they intersect."""
    hit = np.ones(ca.shape[0], dtype=bool)
    for box in (ca, cb):
        for k in (0, 1):
            axis = box[:, k + 1] - box[:, k]
            axis /= np.linalg.norm(axis, axis=1, keepdims=True)
            pa = np.einsum("nij,nj->ni", ca, axis)
            pb = np.einsum("nij,nj->ni", cb, axis)
            hit &= (pa.max(axis=1) >= pb.min(axis=1)) & (pb.max(axis=1) >= pa.min(axis=1))
    return hit


def test_no_two_vehicles_collide(run):
    result, _ = run
    tr = result.tracks
    order = np.lexsort((tr.track_id, tr.frame_id))
    f = tr.frame_id[order]
    xy = np.column_stack([tr.x, tr.y])[order]
    corners = _corners(tr.x, tr.y, tr.psi_rad, tr.length, tr.width)[order]
    starts = np.concatenate([[0], np.nonzero(np.diff(f))[0] + 1, [f.size]])
    min_dist = math.inf
    for a, b in zip(starts[:-1], starts[1:], strict=True):
        if b - a < 2:
            continue
        i, j = np.triu_indices(b - a, k=1)
        d = np.linalg.norm(xy[a + i] - xy[a + j], axis=1)
        min_dist = min(min_dist, float(d.min()))
        near = d < 6.0
        if near.any():
            assert not _overlap(corners[a + i[near]], corners[a + j[near]]).any(), f"two cars overlap in frame {f[a]}"
    assert min_dist > 3.0, f"two cars came within {min_dist:.2f} m (centre to centre)"


# --- decisions --------------------------------------------------------------------------------


def test_decisions_file_round_trips_and_counts(run):
    result, files = run
    back = read_decisions(files["decisions"])
    assert len(back) == len(result.decisions) > 0
    for a, b in zip(result.decisions, back, strict=True):
        assert (a.target_id, a.interacting_id, a.zone_id, a.frame_id, a.kind, a.decision) == (
            b.target_id,
            b.interacting_id,
            b.zone_id,
            b.frame_id,
            b.kind,
            b.decision,
        )
        assert b.p_pass == pytest.approx(a.p_pass, abs=1e-6)
    s = result.summary()
    assert s["sampled"] > 0 and s["forced"] > 0 and s["decision_free_vehicles"] > 0
    assert s["sampled_pass"] + s["sampled_yield"] == s["sampled"]
    assert s["pairs"] == s["sampled"] + s["forced"]
    zones = {z.regulatory_element_id for z in result.synthetic_map.zones}
    assert {d.zone_id for d in result.decisions} <= zones
    assert all(d.target_id != d.interacting_id for d in result.decisions)


def test_passing_targets_arrive_first_and_yielding_ones_after(run):
    result, _ = run
    tr = result.tracks
    checked = 0
    for d in result.decisions:
        if d.target_arrival_ms < 0 or d.interacting_arrival_ms < 0:
            assert d.frame_id * 100 > result.config.duration_s * 1000 - 30_000, "a pair never completed"
            continue
        assert d.target_arrival_ms > d.timestamp_ms and d.interacting_arrival_ms > d.timestamp_ms
        if d.decision == "pass":
            assert d.target_arrival_ms < d.interacting_arrival_ms, d
        else:
            assert d.target_arrival_ms > d.interacting_arrival_ms, d
        # arrival = the sample at which the vehicle is at the conflict point (within one step)
        zone = next(z for z in result.synthetic_map.zones if z.regulatory_element_id == d.zone_id)
        for vid, t_ms in ((d.target_id, d.target_arrival_ms), (d.interacting_id, d.interacting_arrival_ms)):
            m = (tr.track_id == vid) & (tr.timestamp_ms == t_ms)
            gap = math.hypot(tr.x[m][0] - zone.conflict_point[0], tr.y[m][0] - zone.conflict_point[1])
            assert gap <= 1.2
        checked += 1
    assert checked >= 10


def test_decision_window_is_the_last_second_of_both(monkeypatch):
    seen = []

    def spy(window: PairWindow) -> float:
        seen.append(window)
        return ttc_rule_prob_pass_window(window)

    result = simulate_scenario(ScenarioConfig(duration_s=150.0, seed=2), prob_pass=spy)
    assert len(seen) == len(result.decisions) > 0
    for w, d in zip(seen, result.decisions, strict=True):
        assert w.s_target.shape == w.v_target.shape == w.s_interacting.shape == (10,)
        assert w.s_target[-1] == pytest.approx(d.s_target) and w.s_interacting[-1] == pytest.approx(d.s_interacting)
        assert w.v_target[-1] == pytest.approx(d.v_target) and w.v_interacting[-1] == pytest.approx(d.v_interacting)
        assert np.all(np.diff(w.s_target) >= 0) and np.all(w.s_target < 0) and np.all(w.s_interacting < 0)
        # positions and speeds agree: s advances by about v * dt per sample
        np.testing.assert_allclose(np.diff(w.s_target), 0.5 * (w.v_target[1:] + w.v_target[:-1]) * 0.1, atol=0.02)
        assert w.stop_line_s == d.stop_line_s < 0
        assert d.p_pass == pytest.approx(ttc_rule_prob_pass_window(w))


def test_sampled_decisions_follow_the_model_probabilities():
    """Among sampled decisions the number of passes in each Pr(pass) bin matches the sum of the
    probabilities: under Bernoulli(p) draws the count has mean sum(p) and variance sum(p (1 - p)),
    so a deviation beyond 3.5 standard deviations (+1 for discreteness) would happen by chance with
    probability < 0.1 %. The run is deterministic on one machine (a fixed check there, not a flaky one), but
    the chaotic simulation takes another path on another CPU: what is asserted is a statistic that holds for
    any path, with counts far below a run's (98 sampled, 22 below 0.5, 76 above on the reference machine)."""
    result = simulate_scenario(ScenarioConfig(duration_s=1200.0, seed=11))
    sampled = [d for d in result.decisions if d.kind == "sampled"]
    p = np.array([d.p_pass for d in sampled])
    y = np.array([d.decision == "pass" for d in sampled])
    assert p.size >= 80
    assert (p < 0.5).sum() >= 15 and (p >= 0.5).sum() >= 30, "decisions must cover both sides of 0.5"
    for lo, hi in ((0.0, 0.5), (0.5, 0.8), (0.8, 1.01)):
        m = (p >= lo) & (p < hi)
        expected, sd = p[m].sum(), math.sqrt((p[m] * (1 - p[m])).sum())
        assert abs(y[m].sum() - expected) <= 3.5 * sd + 1.0, (lo, hi, int(y[m].sum()), expected, sd)
    # forced pairs are those without a choice: a forced pass is never one the TTC rule finds unlikely
    forced_target = [d for d in result.decisions if d.kind == "forced_target"]
    assert forced_target and np.median([d.p_pass for d in forced_target]) > 0.9


def test_constant_probability_gives_that_pass_rate():
    # The seeded simulation is chaotic: its decision count differs between CPUs (58 of 900 s on one machine,
    # 60+ on another), so the test runs long enough that any machine gets plenty (108 on the reference
    # machine) and asserts statistics only.
    result = simulate_scenario(ScenarioConfig(duration_s=1500.0, seed=5), prob_pass=lambda w: 0.3)
    sampled = [d for d in result.decisions if d.kind == "sampled"]
    n = len(sampled)
    passes = sum(d.decision == "pass" for d in sampled)
    assert n >= 60
    assert abs(passes - 0.3 * n) <= 3.5 * math.sqrt(0.3 * 0.7 * n) + 1.0
    assert all(d.p_pass == 0.3 for d in result.decisions)


def test_bad_model_output_and_config_are_rejected():
    with pytest.raises(ValueError, match="outside"):
        simulate_scenario(ScenarioConfig(duration_s=120.0, seed=1), prob_pass=lambda w: 1.5)
    with pytest.raises(ValueError, match="kind"):
        ScenarioConfig(kind="intersection")
    with pytest.raises(ValueError, match="arrival_rate"):
        ScenarioConfig(arrival_rate=0.0)
    with pytest.raises(ValueError, match="history_samples"):
        ScenarioConfig(history_samples=2)


def test_read_decisions_names_file_and_line(tmp_path):
    path = tmp_path / "decisions.csv"
    path.write_text(",".join(DECISION_COLUMNS) + "\n" + ",".join(["1"] * 5 + ["sampled", "pass"] + ["x"] * 8) + "\n")
    with pytest.raises(ValueError, match=r"decisions\.csv:2"):
        read_decisions(path)
    path.write_text("a,b\n")
    with pytest.raises(ValueError, match="header"):
        read_decisions(path)


def test_max_vehicles_and_merge_roles(merge_run):
    result = simulate_scenario(ScenarioConfig(kind="merge", duration_s=300.0, seed=1, max_vehicles=12))
    assert result.n_vehicles == 12
    merged, _ = merge_run
    zone = merged.synthetic_map.zones[0]
    assert {d.zone_id for d in merged.decisions} == {zone.regulatory_element_id}
    # targets come from the ramp (below the main road before the merge), interacting cars from the main road
    tr = merged.tracks
    for d in [d for d in merged.decisions if d.s_target < -5.0][:20]:
        for vid, below in ((d.target_id, True), (d.interacting_id, False)):
            m = (tr.track_id == vid) & (tr.frame_id == d.frame_id)
            assert (tr.y[m][0] < -1.0) == below


def test_helpers_of_the_driver_model():
    p = drivers.DriverParams(desired_speed=10.0)
    assert drivers.idm_acceleration(10.0, math.inf, 0.0, p) == pytest.approx(0.0)
    assert drivers.idm_acceleration(5.0, 5.0, 3.0, p) < -p.comfortable_decel
    # the ACC model brakes less than the IDM when a car cuts in ahead at the same speed
    assert drivers.acc_acceleration(8.0, 4.0, 8.0, 0.0, p) > drivers.idm_acceleration(8.0, 4.0, 0.0, p)
    # arrive no earlier than: 10 m/s, 20 m in 4 s -> constant deceleration 2.5 m/s^2 (still moving at 4 s)
    assert drivers.deceleration_to_delay(10.0, 4.0, 20.0) == pytest.approx(2.5)
    # ... or stop: 10 m/s, 10 m in 10 s -> stop in 10 m, b = v^2 / (2 d) = 5
    assert drivers.deceleration_to_delay(10.0, 10.0, 10.0) == pytest.approx(5.0)
    assert drivers.deceleration_to_delay(10.0, 1.0, 20.0) == 0.0
    assert drivers.deceleration_to_delay(1.0, 1.0, 0.0) == math.inf
    assert drivers.time_to_reach(20.0, 0.0, 2.0, 10.0) == pytest.approx(math.sqrt(20.0))
    assert drivers.time_to_reach(35.0, 0.0, 2.0, 10.0) == pytest.approx(5.0 + 1.0)


def test_busy_roundabout_keeps_flowing():
    """At 0.12 vehicles/s per entry (1700 veh/h into the roundabout) queues form but the ring never
    locks up (the zipper and blocked-zone rules): no car stands still for more than a minute and
    the number of cars in the scene stays bounded."""
    result = simulate_scenario(ScenarioConfig(duration_s=600.0, seed=21, arrival_rate=0.12))
    tr = result.tracks
    longest = 0
    for _, t in tr.iter_tracks():
        still = np.concatenate([[0], (np.hypot(t.vx, t.vy) < 0.1).astype(int), [0]])
        d = np.diff(still)
        if (d == 1).any():
            longest = max(longest, int((np.nonzero(d == -1)[0] - np.nonzero(d == 1)[0]).max()))
    assert longest < 600, f"a car stood still for {longest / 10:.0f} s"
    per_frame = np.bincount(tr.frame_id)
    # bounds, not a seeded run's numbers (37 cars at most, 303 vehicles on the reference machine)
    assert per_frame[-600:].max() < 50
    assert result.n_vehicles > 250


def test_case_extraction_recovers_the_decisions(roundabout_run):
    """The project's own case extraction (scene from the written map, cases from the written
    tracks) labels every pair it finds as the generator decided it, and finds most pairs."""
    scene_mod = pytest.importorskip("cpt_predictor.scene")
    data = pytest.importorskip("cpt_predictor.data")
    result, files = roundabout_run
    scene = scene_mod.Scene.from_map(files["map"])
    cases = data.extract_file(scene, files["tracks"]).cases
    found = {(c.zone_id, c.target_id, c.interacting_id): c for c in cases}
    truth = {(f"rule_{d.zone_id}", d.target_id, d.interacting_id): d for d in result.decisions}
    both = set(found) & set(truth)
    assert len(both) >= 0.6 * len(truth)
    for key in both:
        assert bool(found[key].label_pass) == (truth[key].decision == "pass"), key

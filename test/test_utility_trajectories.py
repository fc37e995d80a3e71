"""The Assumption-2 utilities (section III-B-2) and the batched interior-point solver behind them."""

import casadi as ca
import numpy as np
import pytest

from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility import features as F  # noqa: N812
from cpt_predictor.utility import pair_utilities
from cpt_predictor.utility.solver import NO_BOUND, _newton_band, objective, solve_batch, structure_for
from cpt_predictor.utility.trajectories import (
    CLEARANCE_M,
    CONFLICT_MARGIN_M,
    braking_positions,
    constant_speed_positions,
)

MODEL = UtilityModel()  # features speed, acceleration, jerk, proximity; theta (1, 1, 1, -1); N = 30
DT, N = MODEL.dt, MODEL.horizon


def _history(s0, v0, a0=0.0):
    s0, v0, a0 = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float)) for a in (s0, v0, a0)))
    return np.stack([s0 - 2 * v0 * DT + a0 * DT**2, s0 - v0 * DT, s0], axis=1)


def _random_pairs(rng, B):
    hist = _history(rng.uniform(-40, -1, B), rng.uniform(0, 12, B), rng.uniform(-2, 2, B))
    s_I, v_I = rng.uniform(-40, 5, B), rng.uniform(0, 12, B)
    line = np.where(rng.random(B) < 0.5, np.nan, rng.uniform(-8, -3, B))
    return hist, s_I, v_I, line


@pytest.fixture(scope="module")
def batch():
    args = _random_pairs(np.random.default_rng(7), 300)
    return args, pair_utilities(*args, MODEL, return_trajectories=True)


def _kin(hist, x):
    return F.kinematics(F.trajectory(hist, x), DT)


def test_speed_only_optimum_converges_to_v_traffic():
    speed_only = UtilityModel(theta=(1.0, 0.0, 0.0, 0.0))
    for v0 in (2.0, 4.0, 12.0, 15.0):
        r = pair_utilities(_history(-80.0, v0), -500.0, 0.0, np.nan, speed_only, return_trajectories=True)
        v, acc, _ = _kin(_history(-80.0, v0), r.pass_trajectory)
        assert r.converged.all()
        np.testing.assert_allclose(v[0, -10:], speed_only.v_traffic, atol=1e-3)
        # as fast as the acceleration bound allows, monotonically
        assert np.all(np.abs(acc) <= speed_only.decel_max + 1e-9)
        assert np.all(np.diff(v[0]) * np.sign(8.0 - v0) >= -1e-6)


def test_constraints_of_the_optimal_trajectories(batch):
    (hist, s_I, v_I, line), r = batch
    assert r.converged.all()
    # yield: behind its bound at every step; the bound is the stop line (or conflict point - margin) or later
    assert np.all(r.yield_trajectory <= r.yield_bound[:, None] + 1e-9)
    nominal = np.where(np.isnan(line), -CONFLICT_MARGIN_M, line)
    assert np.all(r.yield_bound >= nominal)
    moved = r.yield_bound > nominal
    assert moved.any() and (~moved).any()
    # the bound only moves when braking at 90 % of decel_max cannot stop behind it
    v0 = (hist[:, 2] - hist[:, 1]) / DT
    stop = hist[:, 2] + np.maximum(v0, 0) ** 2 / (2 * 0.9 * MODEL.decel_max)
    assert np.all(stop[moved] > nominal[moved] - 0.1 - 1e-9)
    # every optimised trajectory respects the acceleration bounds (default accel_max = decel_max)
    for x in (r.pass_trajectory, r.yield_trajectory, r.noyield_trajectory):
        acc = _kin(hist, x)[1]
        assert acc.min() >= -MODEL.decel_max - 1e-9 and acc.max() <= MODEL.decel_max + 1e-9


def test_noyield_trajectory_brakes_at_the_bound_after_k0(batch):
    (hist, s_I, v_I, line), r = batch
    assert (r.k0 == N).any() and ((r.k0 > 0) & (r.k0 < N)).any() and (r.k0 == 0).any()
    v, acc, _ = _kin(hist, r.noyield_trajectory)
    bound = np.where(np.isnan(line), -CONFLICT_MARGIN_M, line)
    for i in range(len(r.k0)):
        k0 = r.k0[i]
        np.testing.assert_allclose(r.noyield_trajectory[i, :k0], r.pass_trajectory[i, :k0])
        if k0 < N and v[i, k0] > MODEL.decel_max * DT:  # braking at exactly decel_max while moving
            assert acc[i, k0] == pytest.approx(-MODEL.decel_max, abs=1e-6)
        assert np.all(v[i, k0:] >= -1e-9) or v[i, max(k0 - 1, 0)] < 0  # brakes to a stop, never reverses
    # collision-free whenever some k0 is: T not in the conflict zone while I is
    t_in = (r.noyield_trajectory > bound[:, None]) & (r.noyield_trajectory < CLEARANCE_M)
    i_in = (r.interacting_trajectory > -CONFLICT_MARGIN_M) & (r.interacting_trajectory < CLEARANCE_M)
    collide = (t_in & i_in).any(axis=1)
    assert not collide[r.k0 > 0].any()


def test_utility_ordering_with_a_proximity_penalty(batch):
    (hist, s_I, v_I, line), r = batch
    assert MODEL.theta[3] <= 0
    assert np.all(r.u_pass_yield >= r.u_pass_noyield - 1e-9)
    assert np.all(r.u_pass_yield >= r.u_yield - 1e-9)
    # the values are the utilities of the returned trajectories (eq. linear_cost)
    np.testing.assert_allclose(r.u_pass_yield, F.utility(F.trajectory(hist, r.pass_trajectory), MODEL), rtol=1e-12)
    np.testing.assert_allclose(
        r.u_yield, F.utility(F.trajectory(hist, r.yield_trajectory), MODEL, r.interacting_trajectory), rtol=1e-12
    )
    np.testing.assert_allclose(
        r.u_pass_noyield,
        F.utility(F.trajectory(hist, r.noyield_trajectory), MODEL, r.interacting_trajectory),
        rtol=1e-12,
    )


def test_noyield_cases_by_construction():
    hist = _history([-20.0, -20.0, -12.0], [8.0, 8.0, 9.0])
    # I far behind, I already past: nothing to avoid, the passing trajectory is kept whole
    # I waiting inside the conflict zone all horizon: T must stay behind its line
    r = pair_utilities(hist, [-300.0, 20.0, -1.0], [5.0, 8.0, 0.0], np.nan, MODEL, return_trajectories=True)
    assert r.k0.tolist()[:2] == [N, N]
    np.testing.assert_allclose(r.noyield_trajectory[:2], r.pass_trajectory[:2])
    assert r.k0[2] < N
    assert np.all(r.noyield_trajectory[2] <= -CONFLICT_MARGIN_M + 1e-9)
    # braking one step later would cross the line
    later = np.concatenate(
        [
            r.pass_trajectory[2, : r.k0[2] + 1],
            braking_positions(
                r.pass_trajectory[2, r.k0[2] : r.k0[2] + 1],
                (r.pass_trajectory[2, r.k0[2]] - (r.pass_trajectory[2, r.k0[2] - 1] if r.k0[2] else hist[2, 2]))
                / DT
                * np.ones(1),
                N - r.k0[2] - 1,
                DT,
                MODEL.decel_max,
            )[0],
        ]
    )
    assert later.max() > -CONFLICT_MARGIN_M
    # no proximity term: I absent -> u_pass_noyield = u_pass_yield + theta_prox * sum phi_prox
    prox = F.feature_sums(F.trajectory(hist[0], r.pass_trajectory[0]), MODEL, r.interacting_trajectory[0])[3]
    assert r.u_pass_noyield[0] == pytest.approx(r.u_pass_yield[0] + MODEL.theta[3] * prox)


def test_stop_line_is_respected():
    hist = _history([-30.0, -30.0], [10.0, 10.0])
    r = pair_utilities(hist, [-10.0, -10.0], [6.0, 6.0], [-8.0, np.nan], MODEL, return_trajectories=True)
    assert r.yield_bound.tolist() == [-8.0, -CONFLICT_MARGIN_M]
    assert r.yield_trajectory[0].max() <= -8.0 + 1e-9
    assert r.yield_trajectory[1].max() <= -CONFLICT_MARGIN_M + 1e-9
    assert r.yield_trajectory[1].max() > -8.0  # the line matters


def test_deterministic_and_batch_independent():
    args = _random_pairs(np.random.default_rng(3), 12)
    a = pair_utilities(*args, MODEL)
    b = pair_utilities(*args, MODEL)
    for f in ("u_pass_yield", "u_pass_noyield", "u_yield", "k0", "yield_bound"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    # a pair's numbers do not depend on the other pairs of the batch (bit for bit)
    for i in (0, 5, 11):
        one = pair_utilities(*(np.asarray(x)[i : i + 1] for x in args), MODEL)
        for f in ("u_pass_yield", "u_pass_noyield", "u_yield", "k0", "yield_bound"):
            assert getattr(one, f)[0] == getattr(a, f)[i], f
    assert a.pass_trajectory is None  # trajectories only on request
    # longer histories: only the last three samples count
    longer = np.concatenate([np.zeros((12, 4)), np.asarray(args[0])], axis=1)
    np.testing.assert_array_equal(pair_utilities(longer, *args[1:], MODEL).u_yield, a.u_yield)


def test_bad_input_is_rejected():
    hist = _history([-20.0, -10.0], [5.0, 5.0])
    with pytest.raises(ValueError, match="s_hist_T has shape"):
        pair_utilities(np.zeros((2, 2)), [0, 0], [1, 1], [np.nan, np.nan], MODEL)
    with pytest.raises(ValueError, match=r"s_hist_T\[1\]"):
        pair_utilities(np.where([[False] * 3, [False, True, False]], np.nan, hist), [0, 0], [1, 1], np.nan, MODEL)
    with pytest.raises(ValueError, match=r"v_I\[0\] = nan"):
        pair_utilities(hist, [0, 0], [np.nan, 1], np.nan, MODEL)
    with pytest.raises(ValueError, match="s_I has shape"):
        pair_utilities(hist, [0, 0, 0], [1, 1], np.nan, MODEL)
    with pytest.raises(ValueError, match="accel_max"):
        pair_utilities(hist, [0, 0], [1, 1], np.nan, MODEL, accel_max=0.0)
    empty = pair_utilities(np.zeros((0, 3)), [], [], [], MODEL)
    assert empty.u_yield.shape == (0,)


# --- the solver -----------------------------------------------------------------------------


def _ipopt(model, hist, theta, s_I, bound, x0, decel, accel):
    x = ca.MX.sym("x", N)
    s = F.trajectory(ca.DM(hist), x)
    u = F.linear_utility(theta, F.feature_sums(s, model, ca.DM(s_I)))
    acc = F.kinematics(s, model.dt)[1]
    solver = ca.nlpsol(
        "ref",
        "ipopt",
        {"x": x, "f": -u, "g": ca.vertcat(acc, x)},
        {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": 1e-9, "ipopt.nlp_scaling_method": "none"},
    )
    sol = solver(
        x0=x0, lbg=np.r_[-decel * np.ones(N), -np.inf * np.ones(N)], ubg=np.r_[accel * np.ones(N), bound * np.ones(N)]
    )
    return -float(sol["f"]), np.asarray(sol["x"]).ravel()


def test_solutions_are_local_maxima_verified_by_ipopt(batch):
    """KKT check: IPOPT started at our solution finds nothing better nearby (pass and yield problems)."""
    (hist, s_I, v_I, line), r = batch
    th_pass = np.array([1.0, 1.0, 1.0, 0.0])
    for i in range(0, 300, 50):
        for x, theta, bound, ours in (
            (r.pass_trajectory[i], th_pass, NO_BOUND, r.u_pass_yield[i]),
            (r.yield_trajectory[i], np.array(MODEL.theta), r.yield_bound[i], r.u_yield[i]),
        ):
            u_ref, x_ref = _ipopt(MODEL, hist[i], theta, r.interacting_trajectory[i], bound, x, 6.0, 6.0)
            assert u_ref <= ours + 1e-6
            assert np.abs(x_ref - x).max() < 1e-2


def test_agrees_with_ipopt_from_the_same_start():
    """Where the utility is close to concave (wide scales) both find the same optimum."""
    model = UtilityModel(scales=(5.0, 4.0, 10.0, 10.0))
    rng = np.random.default_rng(0)
    B = 6
    hist = _history(rng.uniform(-40, -15, B), rng.uniform(4, 10, B), rng.uniform(-0.5, 0.5, B))
    s_I = constant_speed_positions(rng.uniform(-30, -10, B), rng.uniform(4, 8, B), N, DT)
    x0 = constant_speed_positions(hist[:, 2], (hist[:, 2] - hist[:, 1]) / DT, N, DT)
    theta = np.tile(model.theta, (B, 1))
    bound = np.full(B, 0.0)  # far enough to be reachable only by the fastest
    res = solve_batch(model, hist, theta, s_I, np.where(np.arange(B) % 2 == 0, NO_BOUND, bound), x0, 6.0, 6.0)
    assert res.converged.all()
    for i in range(B):
        b = NO_BOUND if i % 2 == 0 else 0.0
        u_ref, x_ref = _ipopt(model, hist[i], theta[i], s_I[i], b, x0[i], 6.0, 6.0)
        assert res.utility[i] == pytest.approx(u_ref, abs=1e-6)
        np.testing.assert_allclose(res.x[i], x_ref, atol=1e-2)  # the last steps are weakly determined


def test_solver_maps_match_the_feature_code_and_casadi():
    rng = np.random.default_rng(2)
    st = structure_for(MODEL, N)
    hist = _history(rng.uniform(-30, -10, 4), rng.uniform(2, 10, 4))
    x = constant_speed_positions(hist[:, 2], rng.uniform(2, 10, 4), N, DT) + rng.normal(0, 0.05, (4, N))
    s_I = rng.uniform(-20, 0, (4, N))
    theta = rng.normal(size=(4, 4))
    u_feat = np.array(
        [F.linear_utility(theta[i], F.feature_sums(F.trajectory(hist[i], x[i]), MODEL, s_I[i])) for i in range(4)]
    )
    np.testing.assert_allclose(objective(MODEL, hist, theta, s_I, x), u_feat, rtol=1e-12)
    # the band Newton matrix with unclipped curvature and no constraints is casadi's exact Hessian of -u
    z = x @ st.D.T + hist @ st.EhT + s_I @ st.EIT + st.ec
    th_rows = np.repeat(theta, N, axis=1)
    phi = np.exp(-((z * st.inv_scale) ** 2))
    curv = th_rows * phi * (2 * st.inv_scale**2 - 4 * st.inv_scale**4 * z * z)
    ab = _newton_band(st, curv, np.zeros((4, 3 * N)))
    xs = ca.SX.sym("x", N)
    for i in range(4):
        u = F.linear_utility(theta[i], F.feature_sums(F.trajectory(ca.DM(hist[i]), xs), MODEL, ca.DM(s_I[i])))
        H = -np.asarray(ca.Function("h", [xs], [ca.densify(ca.hessian(u, xs)[0])])(x[i]))
        for k in range(st.bandwidth + 1):
            np.testing.assert_allclose(ab[i, : N - k, k], np.diagonal(H, -k), rtol=1e-9, atol=1e-6)
        assert np.abs(np.tril(H, -(st.bandwidth + 1))).max() == 0.0


def test_infeasible_start_is_rejected():
    hist = _history([-10.0], [5.0])
    with pytest.raises(ValueError, match="not strictly feasible"):
        solve_batch(
            MODEL,
            hist,
            np.array([MODEL.theta]),
            np.zeros((1, N)),
            np.array([-20.0]),
            constant_speed_positions(hist[:, 2], [5.0], N, DT),
            6.0,
            6.0,
        )

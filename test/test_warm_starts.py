"""Warm starts: each pair-frame's three problems start from the pair's previous solutions, shifted one step
(utility.solver.shifted_start, utility.trajectories.pair_utilities, online.warm_starts.SolverMemory)."""

from __future__ import annotations

import numpy as np
import pytest

from cpt_predictor.formats.prediction_rows import PairKey
from cpt_predictor.model.model_file import UtilityModel, default_model_path, load_model
from cpt_predictor.online.warm_starts import SolverMemory
from cpt_predictor.pair.pair_model import PairWindows, pair_inputs
from cpt_predictor.utility.solver import MU_WARM, NO_BOUND, shifted_start, solve_batch
from cpt_predictor.utility.trajectories import constant_speed_positions

MODEL = load_model(default_model_path())
DT = float(MODEL.utility.dt)
N = int(MODEL.utility.horizon)


def test_shifted_start_continues_a_constant_acceleration_trajectory():
    a, v0, s0 = 0.8, 4.0, -30.0
    t = np.arange(-2, N + 2) * DT
    s = s0 + v0 * t + 0.5 * a * t * t  # s at steps -2 .. N + 1
    lam = np.arange(3 * N, dtype=float).reshape(1, 3, N)
    x, lam0 = shifted_start(s[None, 1:4], s[None, :3], s[None, 3:N + 3], lam, [1], DT)
    np.testing.assert_allclose(x[0], s[4:N + 4], atol=1e-9)  # one step on along the same trajectory
    np.testing.assert_array_equal(lam0[0, :, :-1], lam[0, :, 1:])
    np.testing.assert_array_equal(lam0[0, :, -1], lam[0, :, -1])
    x2, _ = shifted_start(s[None, 1:4], s[None, :3], s[None, 3:N + 3], lam, [0], DT)
    np.testing.assert_allclose(x2[0, :-1] - x[0, :-1], 0.0, atol=1e-9)  # same accelerations, 0 steps: one behind


def _run(frames: int, s0: float = -38.0, v0: float = 9.0, decel: float = 0.6, jump_at: int | None = None):
    """A target slowing down towards its line and an interacting vehicle on the ring: windows per frame."""
    W = 10
    k = np.arange(frames + W)
    t = k * DT
    sT = s0 + v0 * t - 0.5 * decel * t * t
    vT = v0 - decel * t
    if jump_at is not None:
        sT[jump_at + W - 1:] += 5.0  # the tracker's position jumps by 5 m
    sI, vI = -55.0 + 7.0 * t, np.full_like(t, 7.0)
    out = []
    for f in range(frames):
        sl = slice(f, f + W)
        out.append(PairWindows(s_T=sT[sl][None], v_T=vT[sl][None], s_I=sI[sl][None], v_I=vI[sl][None],
                               stop_line_s=np.array([-4.0])))
    return out


def _key(f: int) -> PairKey:
    return PairKey("z", "1", "2", 1000 + 100 * f)


def test_warm_started_frames_equal_the_cold_ones_with_fewer_iterations():
    windows = _run(40)
    memory = SolverMemory()
    warm = [memory.inputs([_key(f)], w, MODEL.utility, 1000 + 100 * (f - 1)) for f, w in enumerate(windows)]
    cold_memory = SolverMemory()
    cold = [cold_memory.inputs([_key(f)], w, MODEL.utility, -1) for f, w in enumerate(windows)]  # never warm
    assert memory.stats.warm_pair_frames == 39 and cold_memory.stats.warm_pair_frames == 0
    for a, b in zip(warm, cold, strict=True):
        for name in ("u_pass_yield", "u_pass_noyield", "u_yield", "t_target", "t_brake_in"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-7, err_msg=name)
        np.testing.assert_allclose(a.s_pass, b.s_pass, atol=1e-5)
        np.testing.assert_allclose(a.s_yield, b.s_yield, atol=1e-5)
    # and the cold ones are pair_inputs' own
    np.testing.assert_array_equal(cold[7].u_yield, pair_inputs(windows[7], MODEL.utility).u_yield)
    # the passing problems: warm from the previous frame, the second one deduplicated; the yield problem is
    # cold wherever its shifted start crosses the line (near it, here)
    assert memory.stats.warm[0] == 39
    assert memory.stats.iterations[:2].sum() < 0.3 * cold_memory.stats.iterations[:2].sum()
    assert memory.stats.iterations.sum() < 0.8 * cold_memory.stats.iterations.sum()


def test_a_gap_a_jump_or_another_model_starts_cold():
    windows = _run(12, jump_at=6)
    memory = SolverMemory()
    warm_rows = []
    for f, w in enumerate(windows):
        previous = 1000 + 100 * (f - 1) if f != 3 else 1000  # frame 3: the stream's previous frame is not frame 2
        before = int(memory.stats.warm.sum())
        memory.inputs([_key(f)], w, MODEL.utility, previous)
        warm_rows.append(int(memory.stats.warm.sum()) - before)
    assert warm_rows[0] == 0 and warm_rows[3] == 0 and warm_rows[6] == 0  # new, gap, 5 m jump
    assert warm_rows[1] > 0 and warm_rows[7] > 0
    other = UtilityModel(**{**MODEL.utility.__dict__, "v_traffic": 9.0})
    before = memory.stats.warm_pair_frames
    memory.inputs([_key(12)], windows[-1], other, 1000 + 100 * 11)
    assert memory.stats.warm_pair_frames == before  # solutions of another model are no start


def test_an_infeasible_or_failing_warm_start_is_solved_cold():
    um = UtilityModel()
    B = 3
    s0, v0 = np.array([-30.0, -20.0, -12.0]), np.array([6.0, 8.0, 3.0])
    hist = np.stack([s0 - 2 * v0 * um.dt, s0 - v0 * um.dt, s0], axis=1)
    theta = np.tile(np.asarray(um.theta, dtype=float), (B, 1))
    s_I = constant_speed_positions(np.full(B, -40.0), np.full(B, 7.0), N, um.dt)
    bound = np.full(B, NO_BOUND)
    x_cold = constant_speed_positions(s0, v0, N, um.dt)
    for iters in (100, 2):
        cold = solve_batch(um, hist, theta, s_I, bound, x_cold, 6.0, 6.0, max_iter=iters)
        x_warm = x_cold.copy()
        x_warm[0] += 50.0 * np.arange(1, N + 1) ** 2  # row 0: accelerations out of bounds (infeasible)
        x_warm[1] += 0.004 * np.sin(np.arange(N))  # row 1: a poor, feasible start
        lam = np.full((B, 3, N), 0.01)
        warm = solve_batch(um, hist, theta, s_I, bound, x_warm, 6.0, 6.0, max_iter=iters, mu_init=MU_WARM,
                           lam_init=lam, cold_x0=x_cold)
        assert not warm.warm[0]
        np.testing.assert_array_equal(warm.x[0], cold.x[0])
        if iters == 2:  # a warm start that does not converge in the iterations given: solved cold
            assert not warm.converged[1] or warm.warm[1]
            if not warm.warm[1]:
                np.testing.assert_array_equal(warm.x[1], cold.x[1])
        else:
            assert warm.converged.all() and warm.warm[1]
            np.testing.assert_allclose(warm.utility, cold.utility, atol=1e-8)
    with pytest.raises(ValueError, match="not strictly feasible"):
        solve_batch(um, hist, theta, s_I, bound, x_warm, 6.0, 6.0)


def test_kernel_threads_give_one_threads_numbers_bit_for_bit():
    # 400 frames of 10 pairs, warm where the frames follow: the kernel's batches split over 2 threads
    from cpt_predictor.utility.solver import MIN_PROBLEMS_PER_THREAD, kernel_threads

    rng = np.random.default_rng(3)
    frames = _run(40)
    batch = [PairWindows(s_T=np.concatenate([w.s_T + rng.normal(0, 0.3) for _ in range(40)]),
                         v_T=np.concatenate([w.v_T * rng.uniform(0.8, 1.2) for _ in range(40)]),
                         s_I=np.concatenate([w.s_I + rng.normal(0, 3.0) for _ in range(40)]),
                         v_I=np.concatenate([w.v_I for _ in range(40)]), stop_line_s=np.full(40, -4.0))
             for w in frames[:6]]
    assert 3 * len(batch[0]) >= 2 * MIN_PROBLEMS_PER_THREAD  # large enough to be split
    keys = [PairKey("z", str(i), "x", 1000 + 100 * f) for f in range(6) for i in range(40)]
    results = {}
    for threads in (1, 2):
        memory = SolverMemory()
        with kernel_threads(threads):
            results[threads] = [memory.inputs(keys[40 * f:40 * (f + 1)], w, MODEL.utility, 1000 + 100 * (f - 1))
                                for f, w in enumerate(batch)]
        assert memory.stats.warm_pair_frames == 5 * 40
    from cpt_predictor.utility import solver

    assert 2 in solver._pools  # the batches were split
    for a, b in zip(results[1], results[2], strict=True):
        for name in ("u_pass_yield", "u_pass_noyield", "u_yield", "s_pass", "s_yield"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name

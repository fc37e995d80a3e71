"""The pass and yield modes of a pair as forecasts: the Intelligent Driver Model from T's present state.

Each decision's driver (:class:`~cpt_predictor.model.mode_parameters.DriverParameters`) follows the IDM
(Treiber, Hennecke, Helbing, Phys. Rev. E 62, 1805, 2000, eqs. (1)-(2)) along T's merging path:

    a_IDM(s, v, t) = a [1 - (v / v_0)^4 - (s*(v) / (s_obs - s))^2]   while the obstacle stands,
    s*(v) = s_0 + max(0, v T + v^2 / (2 sqrt(a b)))                   (the obstacle stands: Delta v = v),

and without the last term on a free road.  The pass mode drives freely; the yield mode drives towards a
virtual standing obstacle at ``obstacle_s`` (relative to the conflict point) until ``release_headway_s``
after the interacting vehicle I, at constant speed, has left the conflict zone (3 m past the conflict point,
:data:`~cpt_predictor.utility.trajectories.CLEARANCE_M`; never, for a standing I), then freely: the way
traffic lights and stop lines are modelled in IDM simulations (Treiber and Kesting, *Traffic Flow
Dynamics*, Springer 2013, section 11.3.4: a standing virtual vehicle).  An obstacle T is already past
does not hold it.

Both start from T's present state: the acceleration is

    a(t) = a_IDM(s(t), v(t), t) + (a_now - a_IDM(s_now, v_now, 0)) exp(-t / tau),

so that at short horizons a mode is the constant-acceleration extrapolation and the driver model takes
over within a few tau; braking is bounded by ``max_decel``.  Integration: the ballistic update (Treiber and
Kanagaraj, *Comparing numerical integration schemes for time-continuous car-following models*, Physica A
419, 2015: s += v h + a h^2 / 2, v += a h, a vehicle that would reverse stops where v reaches 0) at steps of
at most :data:`H_MAX_S`; a mode step of ``step_s`` is a whole number of them, so modes of any step agree
where their times meet.  The horizon is free: past the utility's 3 s the drivers carry on (the yield mode
waits, then sets off), along the path beyond the conflict point (:mod:`cpt_predictor.formats.modes` maps
them on the zone's path extended by the map's lanes).

Compiled with numba (``cache=True``); a frame of 50 pairs and 15 s costs ~0.1 ms.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.model.mode_parameters import DriverParameters, ModeParameters
from cpt_predictor.utility.outcomes import constant_speed_times
from cpt_predictor.utility.trajectories import CLEARANCE_M

FloatArray = NDArray[np.float64]

#: Longest integration step (s): the data's sampling period.
H_MAX_S = 0.1
#: A gap to the obstacle below this (m) brakes at ``max_decel`` (the interaction term diverges at 0).
MIN_GAP_M = 0.05


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _roll_out(s0: np.ndarray, v0: np.ndarray, a0: np.ndarray, obstacle: np.ndarray, release: np.ndarray,
              v_des: float, a_max: float, b: float, t_head: float, jam: float, tau: float, max_decel: float,
              h: float, every: int, out: np.ndarray) -> None:
    """out[i, k] = s at (k + 1) * every * h of row i (see the module docstring); NaN obstacle: free road."""
    sq = 2.0 * math.sqrt(a_max * b)
    decay_step = math.exp(-h / tau)
    n = out.shape[1]
    for i in range(s0.shape[0]):
        s, v = s0[i], max(v0[i], 0.0)
        stop = obstacle[i]
        blocked = stop == stop and stop - s > 0.0  # an obstacle T is past does not hold it
        offset, decay = 0.0, 1.0
        for j in range(n * every + 1):
            t = j * h
            r = v / v_des
            acc = a_max * (1.0 - r * r * r * r)
            if blocked and t < release[i]:
                gap = stop - s
                if gap > MIN_GAP_M:
                    want = jam + max(0.0, v * t_head + v * v / sq)
                    acc -= a_max * (want / gap) ** 2
                else:
                    acc = -max_decel
            if acc < -max_decel:
                acc = -max_decel
            if j == 0:
                offset = a0[i] - acc
            acc += offset * decay
            decay *= decay_step
            if j > 0 and j % every == 0:
                out[i, j // every - 1] = s
            if j == n * every:
                break
            v_next = v + acc * h
            if v_next < 0.0:
                if acc < 0.0:
                    s -= v * v / (2.0 * acc)
                v = 0.0
            else:
                s += v * h + 0.5 * acc * h * h
                v = v_next


def integration_step(step_s: float) -> tuple[float, int]:
    """(h, m): the integration step h <= :data:`H_MAX_S` and the m steps per mode step (``step_s`` = m h)."""
    if not step_s > 0.0:
        raise ValueError(f"the mode step must be > 0 s, got {step_s}")
    m = max(1, math.ceil(step_s / H_MAX_S - 1e-9))
    return step_s / m, m


def driver_positions(s0: ArrayLike, v0: ArrayLike, a0: ArrayLike, driver: DriverParameters, max_decel: float,
                     step_s: float, n: int, obstacle_s: ArrayLike = math.nan, release_s: ArrayLike = math.inf
                     ) -> FloatArray:
    """(P, n) T's s at k * step_s, k = 1..n, of one driver from the present (s0, v0, a0) (module docstring).

    ``obstacle_s`` (P,) or a scalar: where the virtual obstacle stands (NaN: none), until ``release_s``
    seconds from now.  A row with a non-finite state gives NaN.
    """
    s0 = np.ascontiguousarray(np.atleast_1d(np.asarray(s0, dtype=float)))
    shape = s0.shape
    v0, a0, obstacle, release = (np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), shape))
                                 for x in (v0, a0, obstacle_s, release_s))
    out = np.empty((shape[0], int(n)))
    if n > 0 and shape[0] > 0:
        h, every = integration_step(float(step_s))
        _roll_out(s0, v0, a0, obstacle, release, float(driver.desired_speed), float(driver.max_accel),
                  float(driver.comfort_decel), float(driver.time_headway_s), float(driver.jam_gap_m),
                  float(driver.relax_time_s), float(max_decel), h, every, out)
    return out


def present_state(s_T: ArrayLike, v_T: ArrayLike, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(s, v, a) now from T's history window (B, W >= 3) at ``dt``: the last sample, a = (v_0 - v_-2) / (2 dt).

    The same acceleration as the constant-acceleration baseline (:mod:`cpt_predictor.evaluation.trajectories`).
    """
    s = np.atleast_2d(np.asarray(s_T, dtype=float))
    v = np.atleast_2d(np.asarray(v_T, dtype=float))
    return s[:, -1].copy(), v[:, -1].copy(), (v[:, -1] - v[:, -3]) / (2.0 * float(dt))


def clear_time(s_I: ArrayLike, v_I: ArrayLike) -> FloatArray:
    """(B,) when I, at its present speed, has left the conflict zone (s = +CLEARANCE_M): 0 if it has, inf standing."""
    return constant_speed_times(np.asarray(s_I, dtype=float).reshape(-1), np.asarray(v_I, dtype=float).reshape(-1),
                                CLEARANCE_M, math.inf)


def mode_positions(s0: ArrayLike, v0: ArrayLike, a0: ArrayLike, t_clear: ArrayLike, params: ModeParameters,
                   step_s: float, n: int) -> tuple[FloatArray, FloatArray]:
    """(s_pass, s_yield), each (P, n): the two modes at k * step_s, k = 1..n (module docstring)."""
    s_pass = driver_positions(s0, v0, a0, params.pass_driver, params.max_decel, step_s, n)
    s_yield = driver_positions(s0, v0, a0, params.yield_driver, params.max_decel, step_s, n,
                               obstacle_s=params.obstacle_s,
                               release_s=np.asarray(t_clear, dtype=float) + params.release_headway_s)
    return s_pass, s_yield


def window_modes(s_T: ArrayLike, v_T: ArrayLike, s_I: ArrayLike, v_I: ArrayLike, dt: float, params: ModeParameters,
                 step_s: float, n: int) -> tuple[FloatArray, FloatArray]:
    """(s_pass, s_yield) (B, n) of B pairs from their history windows (``PairWindows``' s_T, v_T, s_I, v_I)."""
    s0, v0, a0 = present_state(s_T, v_T, dt)
    s_I = np.atleast_2d(np.asarray(s_I, dtype=float))
    v_I = np.atleast_2d(np.asarray(v_I, dtype=float))
    return mode_positions(s0, v0, a0, clear_time(s_I[:, -1], v_I[:, -1]), params, step_s, n)


def warm_up() -> None:
    """Compile (or load from numba's cache) the roll-out kernel for one pair and for several: a scalar obstacle or
    release broadcast to one pair stays a read-only view, to several it is copied (writable), and numba compiles
    each kind apart (~30 ms each, at the node's first frame of several pairs when not warmed up)."""
    from cpt_predictor.model.mode_parameters import DEFAULT_MODES

    for n in (1, 2):
        mode_positions(np.full(n, -20.0), np.full(n, 5.0), np.zeros(n), np.full(n, 2.0), DEFAULT_MODES, 0.1, 3)

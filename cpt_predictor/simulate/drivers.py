"""Driver models of the scenario generator: longitudinal control and the pass/yield choice.

Longitudinal control is the ACC model (the Intelligent Driver Model of Treiber, Hennecke &
Helbing 2000 with the constant-acceleration heuristic of Kesting, Treiber & Helbing 2010, which
keeps reactions to a vehicle merging in ahead moderate) along the route, with two extra
constraints at conflict zones, both "arrive no earlier than" rules solved in closed form by
:func:`deceleration_to_delay`:

* a merging driver who yields must not pass the stop line before the circulating vehicle it
  yields to has reached the conflict point (plus a margin): it slows, and stops at the stop line
  if the other one is late;
* a circulating driver whose merging counterpart passes must still be a safe gap short of the
  conflict point when the merging vehicle gets there: it slows only as much as that needs.

The pass/yield choice is made by an injectable :data:`ProbPass` function of a :class:`PairWindow`
(the same inputs the predictor sees: the last second of the Frenet s and speed of both vehicles,
s signed relative to the conflict point).  :func:`ttc_rule_prob_pass_window` is the paper's TTC
rule (eq. ``TTC_model``); :func:`model_prob_pass` builds the CPT model's Pr(pass) from a
:class:`~cpt_predictor.model.model_file.ModelFile`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cpt_predictor.model.decision import time_to_conflict, ttc_rule_prob_pass
from cpt_predictor.model.model_file import ModelFile


@dataclass(frozen=True)
class DriverParams:
    """One driver's IDM parameters and vehicle size (SI units)."""

    desired_speed: float = 8.5
    max_accel: float = 1.5
    comfortable_decel: float = 2.0
    min_gap: float = 2.0
    time_headway: float = 1.2
    length: float = 4.5
    width: float = 1.8


#: IDM acceleration exponent.
IDM_DELTA = 4.0


def idm_acceleration(v: float, gap: float, dv: float, p: DriverParams) -> float:
    """IDM acceleration for speed ``v``, bumper gap ``gap`` to the leader and approach rate ``dv = v - v_leader``.

    ``gap = inf`` is free driving.  Not clamped (the caller bounds it).
    """
    free = 1.0 - (v / max(p.desired_speed, 0.1)) ** IDM_DELTA
    if not np.isfinite(gap):
        return p.max_accel * free
    s_star = p.min_gap + max(0.0, v * p.time_headway + v * dv / (2.0 * np.sqrt(p.max_accel * p.comfortable_decel)))
    return p.max_accel * (free - (s_star / max(gap, 0.1)) ** 2)


#: Coolness factor of the ACC model (Kesting, Treiber & Helbing 2010).
ACC_COOLNESS = 0.99


def acc_acceleration(v: float, gap: float, v_leader: float, a_leader: float, p: DriverParams) -> float:
    """Acceleration of the ACC model: the IDM blended with the constant-acceleration heuristic (CAH).

    Kesting, Treiber & Helbing (2010), "Enhanced intelligent driver model to access the impact of
    driving strategies on traffic capacity", eqs. (7)-(9): where the IDM over-reacts to a small gap
    that is not getting smaller (a vehicle merging in ahead), the CAH keeps braking moderate.
    """
    a_idm = idm_acceleration(v, gap, v - v_leader, p)
    if not np.isfinite(gap):
        return a_idm
    s = max(gap, 0.1)
    a_l = min(a_leader, p.max_accel)
    if v_leader * (v - v_leader) <= -2.0 * s * a_l:
        denom = v_leader * v_leader - 2.0 * s * a_l
        a_cah = v * v * a_l / denom if denom > 1e-9 else a_l
    else:
        a_cah = a_l - (max(v - v_leader, 0.0) ** 2) / (2.0 * s)
    if a_idm >= a_cah:
        return a_idm
    b = p.comfortable_decel
    return (1.0 - ACC_COOLNESS) * a_idm + ACC_COOLNESS * (a_cah + b * np.tanh((a_idm - a_cah) / b))


def deceleration_to_delay(v: float, t: float, distance: float) -> float:
    """The smallest constant deceleration b >= 0 with which a vehicle at speed ``v`` covers at most
    ``distance`` m in the next ``t`` s (speed floored at 0, i.e. it may stop and wait).

    ``inf`` if ``distance <= 0`` and the vehicle is moving (no deceleration achieves that).
    """
    if distance <= 0.0:
        return 0.0 if v <= 0.0 else float("inf")
    if t <= 0.0 or v * t <= distance:
        return 0.0
    b = 2.0 * (v * t - distance) / (t * t)
    if b * t <= v:  # still moving at time t
        return b
    return v * v / (2.0 * distance)  # stops within the distance before time t


def time_to_reach(distance: float, v: float, accel: float, v_max: float) -> float:
    """Time to cover ``distance`` m from speed ``v`` accelerating at ``accel`` up to ``v_max`` (then constant)."""
    if distance <= 0.0:
        return 0.0
    v_max = max(v_max, v, 0.1)
    if accel <= 0.0 or v >= v_max:
        return distance / max(v, 0.1)
    t_acc = (v_max - v) / accel
    d_acc = v * t_acc + 0.5 * accel * t_acc * t_acc
    if distance <= d_acc:
        return (-v + np.sqrt(v * v + 2.0 * accel * distance)) / accel
    return t_acc + (distance - d_acc) / v_max


# --- the pass/yield choice --------------------------------------------------------------------


@dataclass(frozen=True)
class PairWindow:
    """What the decision sees: the last ``K`` samples (oldest first) of both vehicles in Frenet s.

    ``s_*`` are signed relative to the conflict point (negative before it), ``v_*`` speeds (m/s),
    ``stop_line_s`` the stop line's s on the target's (merging) path, ``dt`` the sample period.
    """

    s_target: np.ndarray
    v_target: np.ndarray
    s_interacting: np.ndarray
    v_interacting: np.ndarray
    stop_line_s: float
    dt: float = 0.1


#: A decision model: Pr(the target passes) for one pair window.
ProbPass = Callable[[PairWindow], float]


def ttc_rule_prob_pass_window(window: PairWindow) -> float:
    """Pr(pass) of the TTC rule at the window's last sample, eq. ``TTC_model`` with eq. ``TTC_cal``."""
    ttc_t = time_to_conflict(window.s_target[-1], window.v_target[-1])
    ttc_i = time_to_conflict(window.s_interacting[-1], window.v_interacting[-1])
    return float(ttc_rule_prob_pass(ttc_t, ttc_i))


def model_prob_pass(model: ModelFile) -> ProbPass:
    """Pr(pass) of the CPT model in ``model``: :func:`cpt_predictor.pair.pair_model.predict_windows`, the
    chain the predictor itself uses (Assumption-2 utilities, CPT value, soft-max; section III)."""
    from cpt_predictor.pair.pair_model import PairWindows, predict_windows

    def prob_pass(window: PairWindow) -> float:
        windows = PairWindows(
            s_T=np.asarray(window.s_target, dtype=float)[None, :],
            v_T=np.asarray(window.v_target, dtype=float)[None, :],
            s_I=np.asarray(window.s_interacting, dtype=float)[None, :],
            v_I=np.asarray(window.v_interacting, dtype=float)[None, :],
            stop_line_s=np.asarray([window.stop_line_s], dtype=float),
        )
        return float(np.asarray(predict_windows(windows, model).p_pass).reshape(-1)[0])

    return prob_pass

"""The interactive model's mean log loss as a casadi expression graph: exact gradients for its fit.

:func:`cpt_predictor.pair.cpt_fit.fit_interactive` minimises the mean binary cross-entropy of the interactive
model over up to ~25 parameters on tens of thousands of frames.  With finite differences every L-BFGS-B
iteration costs one evaluation per parameter; here the loss is built once per fit as a casadi graph over the
frames' columns (the same equations as :func:`cpt_predictor.model.decision.interactive_outcome_utilities`,
:func:`~cpt_predictor.model.decision.decide_outcomes`, :func:`cpt_predictor.model.prospect.two_outcome_value`
and the belief), and casadi's reverse mode gives the gradient for about the price of two evaluations.
``test/test_loss_graph.py`` checks the graph against the numpy model (:func:`cpt_predictor.pair.cpt_fit.mean_log_loss`)
and its gradient against finite differences.

Two numerical guards the numpy model does not need (it is never differentiated): powers of a value that may
be 0 (``x^alpha`` at a gain of exactly 0) are taken of ``max(x, 1e-12)`` inside the branch that uses them, and
probabilities entering the weighting function are clipped to [1e-12, 1 - 1e-12].  Both change the loss by
less than 1e-9.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import fields

import casadi as ca
import numpy as np

from cpt_predictor.model.decision import (
    BELIEF_ACCEL_CLIP_MPS2,
    BELIEF_DIST_SCALE_M,
    BELIEF_GAP_CLIP_S,
    BELIEF_SPEED_SCALE_MPS,
    CptParameters,
    InteractionParameters,
)
from cpt_predictor.pair.pair_model import PairInputs

_TINY = 1e-12
#: The parameters the graph can free (the CPT ones, then the interaction ones; ``target_zone`` is discrete).
CPT_NAMES = ("alpha", "beta", "lam", "gamma", "delta", "u0", "temperature", "asc_yield", "lapse")
INTERACTION_NAMES = tuple(f.name for f in fields(InteractionParameters) if f.name != "target_zone")


def _pow(x: ca.MX, a: ca.MX) -> ca.MX:
    """x^a for x >= 0, with a finite derivative at x = 0 (0 there)."""
    return ca.if_else(x > _TINY, ca.fmax(x, _TINY) ** a, 0.0)


def _value(u: ca.MX, p: dict[str, ca.MX]) -> ca.MX:
    """v(u), eq. functional_form_v."""
    return _pow(ca.fmax(u - p["u0"], 0.0), p["alpha"]) - p["lam"] * _pow(ca.fmax(p["u0"] - u, 0.0), p["beta"])


def _weight(q: ca.MX, g: ca.MX) -> ca.MX:
    """w(q), eq. functional_form_w."""
    q = ca.fmin(ca.fmax(q, _TINY), 1.0 - _TINY)
    qg, rg = q**g, (1.0 - q) ** g
    return qg / (qg + rg) ** (1.0 / g)


def _softplus(z: ca.MX) -> ca.MX:
    """log(1 + exp(z)), stably."""
    return ca.fmax(z, 0.0) + ca.log1p(ca.exp(-ca.fabs(z)))


def _two_outcome_value(a: ca.MX, b: ca.MX, p_a: ca.MX, p: dict[str, ca.MX]) -> ca.MX:
    """V{(a, p_a), (b, 1 - p_a)}, rank-dependent (:func:`cpt_predictor.model.prospect.two_outcome_value`)."""
    first_better = a >= b
    hi, lo = ca.fmax(a, b), ca.fmin(a, b)
    p_hi = ca.if_else(first_better, p_a, 1.0 - p_a)
    v_hi, v_lo = _value(hi, p), _value(lo, p)
    w_plus, w_minus = _weight(p_hi, p["gamma"]), _weight(1.0 - p_hi, p["delta"])
    gains = v_hi * w_plus + v_lo * (1.0 - w_plus)
    losses = v_lo * w_minus + v_hi * (1.0 - w_minus)
    mixed = v_hi * w_plus + v_lo * w_minus
    return ca.if_else(lo >= p["u0"], gains, ca.if_else(hi <= p["u0"], losses, mixed))


def interactive_loss(
    inputs: PairInputs,
    label_pass: np.ndarray,
    free: Sequence[str],
    cpt: CptParameters,
    interaction: InteractionParameters,
    exit_probability: np.ndarray | None = None,
    in_belief: bool = False,
    penalty: Callable[[ca.MX, Sequence[str]], ca.MX] | None = None,
) -> Callable[[np.ndarray], tuple[float, np.ndarray]]:
    """f(x) -> (mean log loss + penalty, its gradient) over the ``free`` parameters; the rest fixed.

    ``exit_probability`` (q per frame) with ``in_belief``: the belief is q + (1 - q) p_Iy (the route model's
    fold into the belief; the label-level fold does not enter a fit on frames whose I reached the conflict
    point).  ``penalty(x, free)``: an extra term of the objective (the priors), a casadi expression.
    """
    unknown = [k for k in free if k not in CPT_NAMES + INTERACTION_NAMES]
    if unknown:
        raise ValueError(f"the loss graph cannot free {unknown[0]!r}")
    x = ca.MX.sym("x", len(free))
    p: dict[str, ca.MX] = {}
    for name in CPT_NAMES:
        p[name] = x[free.index(name)] if name in free else ca.MX(float(getattr(cpt, name)))
    for name in INTERACTION_NAMES:
        p[name] = x[free.index(name)] if name in free else ca.MX(float(getattr(interaction, name)))

    def col(a: np.ndarray) -> ca.DM:
        return ca.DM(np.asarray(a, dtype=float).reshape(-1, 1))

    n = len(label_pass)
    # the belief, eq. belief_log_odds
    gap = np.clip(inputs.t_interacting - inputs.t_target, -BELIEF_GAP_CLIP_S, BELIEF_GAP_CLIP_S)
    a_i = np.clip(np.nan_to_num(inputs.a_interacting), -BELIEF_ACCEL_CLIP_MPS2, BELIEF_ACCEL_CLIP_MPS2)
    logit = (p["belief_intercept"] + p["belief_gap"] * col(gap)
             + p["belief_d_target"] * col((inputs.bound_s - inputs.s_target) / BELIEF_DIST_SCALE_M)
             + p["belief_v_target"] * col(inputs.v_target / BELIEF_SPEED_SCALE_MPS)
             + p["belief_d_interacting"] * col(-inputs.s_interacting / BELIEF_DIST_SCALE_M)
             + p["belief_v_interacting"] * col(inputs.v_interacting / BELIEF_SPEED_SCALE_MPS)
             + p["belief_a_interacting"] * col(a_i))
    p_iy = 1.0 / (1.0 + ca.exp(-logit))
    if in_belief and exit_probability is not None:
        q = col(exit_probability)
        p_iy = q + (1.0 - q) * p_iy
    # the outcomes, eq. interactive_outcome_utilities
    zones = inputs.zone_times()
    look = col(np.broadcast_to(zones.lookahead_s, (n,)))
    t_i_in, t_i_out = col(zones.interacting_in), col(zones.interacting_out)
    wait = ca.fmin(ca.fmax(t_i_out + p["wait_headway_s"] - col(zones.target_in), 0.0), look)
    zones = zones.for_target_zone(interaction.target_zone)

    def shared(t_in: np.ndarray, t_out: np.ndarray) -> ca.MX:
        lo = ca.fmax(col(t_in), t_i_in - p["headway_s"])
        hi = ca.fmin(col(t_out), t_i_out + p["headway_s"])
        return col(np.asarray(t_in) < np.broadcast_to(zones.lookahead_s, (n,))) * ca.fmax(hi - lo, 0.0)

    u_pass = col(inputs.u_pass_yield)
    brake = col(inputs.u_pass_noyield) + p["wait_weight"] * wait + p["occupancy_weight"] * shared(
        zones.brake_in, zones.brake_out)
    carry_on = u_pass + p["occupancy_weight"] * shared(zones.target_in, zones.target_out)
    pass_noyield = ca.fmax(brake, carry_on) - u_pass  # outcomes against the reference r = u_pass
    yield_ = col(inputs.u_yield) + p["wait_weight"] * wait - u_pass
    zero = ca.MX.zeros(n, 1)
    v_pass = _two_outcome_value(zero, pass_noyield, p_iy, p)
    a_t = np.clip(np.nan_to_num(inputs.a_target), -BELIEF_ACCEL_CLIP_MPS2, BELIEF_ACCEL_CLIP_MPS2)
    v_pass = v_pass + p["inertia"] * col(a_t)
    v_yield = _value(yield_, p) + p["asc_yield"]
    if "yield_ttc" in free or interaction.yield_ttc != 0.0:  # eq. ttc_yield_constant
        v_yield = v_yield + p["yield_ttc"] * ca.fmin(col(inputs.ttc_target), p["yield_ttc_cap_s"])
    temperature = p["temperature"]
    if "noise_stakes" in free or interaction.noise_stakes != 0.0:
        v = [_value(zero, p), _value(pass_noyield, p), _value(yield_, p)]
        stakes = ca.fmax(ca.fmax(v[0], v[1]), v[2]) - ca.fmin(ca.fmin(v[0], v[1]), v[2])
        temperature = temperature + p["noise_stakes"] * stakes
    margin = (v_pass - v_yield) / temperature
    y = col(np.asarray(label_pass, dtype=float))
    if "lapse" in free or cpt.lapse != 0.0:
        # log(lapse / 2 + (1 - lapse) sigmoid(+-m)) = logaddexp(log(lapse / 2), log(1 - lapse) - softplus(-+m))
        half = ca.log(ca.fmax(p["lapse"], _TINY) / 2.0)
        keep = ca.log(1.0 - p["lapse"])
        a_pass, a_yield = keep - _softplus(-margin), keep - _softplus(margin)
        log_pass = ca.fmax(a_pass, half) + ca.log1p(ca.exp(-ca.fabs(a_pass - half)))
        log_yield = ca.fmax(a_yield, half) + ca.log1p(ca.exp(-ca.fabs(a_yield - half)))
        nll = -(y * log_pass + (1.0 - y) * log_yield)
    else:
        nll = y * _softplus(-margin) + (1.0 - y) * _softplus(margin)
    loss = ca.sum1(nll) / n
    if penalty is not None:
        loss = loss + penalty(x, list(free))
    f = ca.Function("interactive_loss", [x], [loss, ca.gradient(loss, x)])

    def evaluate(values: np.ndarray) -> tuple[float, np.ndarray]:
        out_loss, out_grad = f(np.asarray(values, dtype=float))
        return float(out_loss), np.asarray(out_grad, dtype=float).reshape(-1)

    return evaluate

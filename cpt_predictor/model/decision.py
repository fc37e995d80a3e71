"""The two-driver pass/yield decision (paper section III-A) and the TTC rule (section IV-B).

Notation: T is the target (the merging driver whose decision we predict), I the interacting
driver (already on the priority path).  Longitudinal positions ``s`` are signed relative to
the conflict point: negative before it, positive past it (the paper's Fig. 5).

Utilities (Assumption 2, computed by :mod:`cpt_predictor.utility`):

* ``u_pass_yield``   u(xi_I,y,  xi*_T,p):  T passes and I yields;
* ``u_pass_noyield`` u(xi_I,ny, xi*_T,p):  T tries to pass, I does not yield, T has to brake;
* ``u_yield``        u(xi_I,ny, xi*_T,y):  T yields.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike

from cpt_predictor.model.prospect import FloatArray, expit, prospect_value, two_outcome_value, value, weight

#: A TTC is capped at this many seconds: a stopped (or reversing) vehicle never arrives.
TTC_MAX_S = 60.0
#: Speeds below this (m/s) count as stopped when computing a TTC.
V_STOPPED_MPS = 0.1


class Weighting(str, Enum):
    """How the two outcomes of the passing prospect are weighted (docs/model.md, point 1)."""

    #: The general rank-dependent rule (eqs. decision_weight_1..3): outcomes sorted by utility.
    RANK_DEPENDENT = "rank_dependent"
    #: The pairing printed in eq. decision_making_formulation_1: w+(p_Iy) on the non-yield outcome.
    PAPER_EQ12 = "paper_eq12"


@dataclass(frozen=True)
class CptParameters:
    """Parameters of the CPT decision model (eqs. functional_form_v/w, soft-max-1/2).

    The paper's model is u0 = 0, beta = delta = lambda = 1 (gains only), temperature 1.
    """

    alpha: float = 1.0
    beta: float = 1.0
    lam: float = 1.0
    gamma: float = 1.0
    delta: float = 1.0
    u0: float = 0.0
    temperature: float = 1.0
    weighting: Weighting = Weighting.RANK_DEPENDENT
    #: alternative-specific constant of yielding, added to V(a_y) (the interactive model; 0 in the paper)
    asc_yield: float = 0.0
    #: lapse (trembling-hand) rate: with this probability the choice is made at random (1/2 each), so
    #: Pr(a_p) = lapse / 2 + (1 - lapse) soft-max (Harless & Camerer 1994); 0 in the paper
    lapse: float = 0.0

    @classmethod
    def expected_utility(cls, temperature: float = 1.0) -> CptParameters:
        """The EUT special case: alpha = beta = gamma = delta = lambda = 1, u0 = 0."""
        return cls(temperature=temperature)


def time_to_conflict(s: ArrayLike, v: ArrayLike) -> FloatArray:
    """TTC = s / v to the conflict point, eq. ``TTC_cal``, with ``s`` the remaining distance.

    Here ``s`` is the signed Frenet coordinate (negative before the conflict point), so the
    remaining distance is ``-s``.  Defined everywhere, never NaN or infinite:

    * a vehicle at or past the conflict point (s >= 0) has TTC 0: it has already arrived;
    * a vehicle slower than ``V_STOPPED_MPS`` (stopped, or reversing) and any TTC above
      ``TTC_MAX_S`` get ``TTC_MAX_S``: it is not coming soon.
    """
    s = np.asarray(s, dtype=float)
    v = np.asarray(v, dtype=float)
    remaining = np.maximum(-s, 0.0)
    moving = v >= V_STOPPED_MPS
    ttc = np.where(moving, remaining / np.where(moving, v, 1.0), TTC_MAX_S)
    return np.where(remaining > 0.0, np.minimum(ttc, TTC_MAX_S), 0.0)


def prob_interacting_yields(ttc_target: ArrayLike, ttc_interacting: ArrayLike) -> FloatArray:
    """p_Iy = 1 / (1 + exp(TTC_T - TTC_I)), eq. ``probability_approximation``.

    Higher when the target is ahead in time (TTC_T < TTC_I).  With the TTC conventions of
    :func:`time_to_conflict`, two stopped vehicles give 0.5.
    """
    return expit(np.asarray(ttc_interacting, dtype=float) - np.asarray(ttc_target, dtype=float))


def ttc_rule_prob_pass(ttc_target: ArrayLike, ttc_interacting: ArrayLike) -> FloatArray:
    """The TTC rule model, Pr(a_p) = 1 / (1 + exp(TTC_T - TTC_I)), eq. ``TTC_model``.

    The same expression as p_Iy (the paper derives both from the TTC gap).
    """
    return prob_interacting_yields(ttc_target, ttc_interacting)


def value_pass(
    u_pass_yield: ArrayLike,
    u_pass_noyield: ArrayLike,
    p_iy: ArrayLike,
    params: CptParameters,
) -> FloatArray:
    """V(a_p), the CPT value of passing, eqs. ``prospects`` and ``decision_making_formulation_1``.

    The prospect is {(u_pass_yield, p_Iy), (u_pass_noyield, 1 - p_Iy)}.

    * ``rank_dependent``: :func:`~cpt_predictor.model.prospect.prospect_value` of that prospect; when
      both outcomes are gains and u_pass_yield >= u_pass_noyield this is
      v(u_py) w+(p_Iy) + v(u_pny) (1 - w+(p_Iy)).
    * ``paper_eq12``: the printed pairing, v(u_py) (1 - w+(p_Iy)) + v(u_pny) w+(p_Iy),
      whatever the signs (the paper only considers gains; its w+ is used for both outcomes).

    The two differ by (v(u_py) - v(u_pny)) (2 w+(p_Iy) - 1) in the all-gain case above: they
    agree only when the two outcomes are equally valued or w+(p_Iy) = 1/2.
    """
    u_py = np.asarray(u_pass_yield, dtype=float)
    u_pny = np.asarray(u_pass_noyield, dtype=float)
    p = np.clip(np.asarray(p_iy, dtype=float), 0.0, 1.0)
    if Weighting(params.weighting) is Weighting.PAPER_EQ12:
        w = weight(p, params.gamma)
        v_py = value(u_py, params.u0, params.alpha, params.beta, params.lam)
        v_pny = value(u_pny, params.u0, params.alpha, params.beta, params.lam)
        return v_py * (1.0 - w) + v_pny * w
    u = np.stack(np.broadcast_arrays(u_py, u_pny), axis=-1)
    probs = np.stack(np.broadcast_arrays(p, 1.0 - p), axis=-1)
    return prospect_value(
        u, probs, params.u0, params.alpha, params.beta, params.lam, params.gamma, params.delta
    )


def value_yield(u_yield: ArrayLike, params: CptParameters) -> FloatArray:
    """V(a_y) = v(u_yield) w(1) = v(u_yield), eqs. ``prospects`` and ``decision_making_formulation_2``."""
    return value(u_yield, params.u0, params.alpha, params.beta, params.lam)


def prob_pass_from_values(v_pass: ArrayLike, v_yield: ArrayLike, temperature: ArrayLike = 1.0,
                          lapse: float = 0.0) -> FloatArray:
    """Pr(a_p) = lapse / 2 + (1 - lapse) / (1 + exp((V(a_y) - V(a_p)) / T)), eqs. ``soft-max-1``/``soft-max-2``.

    The paper's temperature is T = 1 and it has no lapse (``lapse`` 0: the plain soft-max).  With a lapse
    rate the driver picks at random with that probability (a trembling hand), so no prediction is surer
    than 1 - lapse / 2.  Numerically stable (:func:`.prospect.expit`): finite inputs never give NaN, and
    Pr(a_y) = 1 - Pr(a_p).
    """
    diff = np.asarray(v_pass, dtype=float) - np.asarray(v_yield, dtype=float)
    p = expit(diff / temperature)
    return p if lapse == 0.0 else 0.5 * lapse + (1.0 - lapse) * p


@dataclass(frozen=True)
class PassYieldDecision:
    """The decision model's output for one or many pairs (arrays broadcast together)."""

    p_pass: FloatArray
    v_pass: FloatArray
    v_yield: FloatArray
    p_interacting_yields: FloatArray

    @property
    def p_yield(self) -> FloatArray:
        """Pr(a_y) = 1 - Pr(a_p)."""
        return 1.0 - self.p_pass


def decide(
    u_pass_yield: ArrayLike,
    u_pass_noyield: ArrayLike,
    u_yield: ArrayLike,
    p_iy: ArrayLike,
    params: CptParameters,
) -> PassYieldDecision:
    """Pr(a_p) of the CPT pass/yield model: V(a_p), V(a_y), then the soft-max (section III)."""
    v_p = value_pass(u_pass_yield, u_pass_noyield, p_iy, params)
    v_y = value_yield(u_yield, params)
    p_pass = prob_pass_from_values(v_p, v_y, params.temperature, params.lapse)
    p_iy_arr = np.broadcast_to(np.asarray(p_iy, dtype=float), np.shape(p_pass))
    return PassYieldDecision(p_pass=p_pass, v_pass=v_p, v_yield=v_y, p_interacting_yields=p_iy_arr)


def conditional_p_pass(
    u_pass_yield: ArrayLike,
    u_pass_noyield: ArrayLike,
    v_yield: ArrayLike,
    params: CptParameters,
    reference: ArrayLike = 0.0,
    weighting: Weighting | str | None = None,
    temperature: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Pr(a_p) with the belief p_Iy fixed to 1 and to 0: (if I yields, if I does not yield).

    The same prospect {(u_py - r, p_Iy), (u_pny - r, 1 - p_Iy)}, the same V(a_y) (``v_yield``, with any
    alternative-specific constant in it) and soft-max, with a degenerate belief: every weighting function
    has w(1) = 1 and w(0) = 0, so

    * ``rank_dependent``: V(a_p | p_Iy = 1) = v(u_py - r) and V(a_p | p_Iy = 0) = v(u_pny - r), whatever
      the signs and the order of the two outcomes;
    * ``paper_eq12`` (the printed pairing, w+(p_Iy) on the non-yield outcome): the other way round,
      V(a_p | 1) = v(u_pny), V(a_p | 0) = v(u_py).

    ``weighting`` None: ``params.weighting`` (the paper's :func:`decide`); the interactive model's
    :func:`decide_outcomes` is rank-dependent whatever ``params.weighting`` says, so it passes
    ``rank_dependent``.  The numbers equal :func:`decide` / :func:`decide_outcomes` with ``p_iy`` 1 and 0
    (tested); NaN where either passing utility is not finite, as there.  ``temperature``: the soft-max's
    (per pair: the interactive model's state-dependent noise, :func:`decision_temperature`); None:
    ``params.temperature``.
    """
    temperature = params.temperature if temperature is None else temperature
    r = np.asarray(reference, dtype=float)
    u_py = np.asarray(u_pass_yield, dtype=float)
    u_pny = np.asarray(u_pass_noyield, dtype=float)
    v_py = value(u_py - r, params.u0, params.alpha, params.beta, params.lam)
    v_pny = value(u_pny - r, params.u0, params.alpha, params.beta, params.lam)
    if Weighting(params.weighting if weighting is None else weighting) is Weighting.PAPER_EQ12:
        v_py, v_pny = v_pny, v_py
    finite = np.isfinite(v_py) & np.isfinite(v_pny)
    v_y = np.asarray(v_yield, dtype=float)
    yields = prob_pass_from_values(np.where(finite, v_py, np.nan), v_y, temperature, params.lapse)
    continues = prob_pass_from_values(np.where(finite, v_pny, np.nan), v_y, temperature, params.lapse)
    return yields, continues


# --- the interactive model: outcome utilities with interaction terms, a belief model ---------------------

#: The belief model's inputs are scaled by these (s, m, m/s) so that its coefficients are comparable.
BELIEF_GAP_CLIP_S = 10.0
BELIEF_DIST_SCALE_M = 10.0
BELIEF_SPEED_SCALE_MPS = 5.0


@dataclass(frozen=True)
class InteractionParameters:
    """What the interactive model learns from labelled decisions, beside the CPT parameters.

    * ``wait_weight`` (<= 0): utility per second the target is held back by letting I go first;
    * ``occupancy_weight`` (<= 0): utility per second T is in the conflict zone within ``headway_s`` of a
      non-yielding I (the critical headway of gap acceptance: T's zone time against I's, widened by it);
    * ``wait_headway_s``: T may go this long after I has left the zone (the follow-up headway);
    * the belief model p_Iy = sigmoid(b0 + b_gap gap + b_dT d_T/10 + b_vT v_T/5 + b_dI d_I/10 + b_vI v_I/5),
      gap = t_I - t_T the arrival-time gap at the conflict point (T along its passing optimum, I at
      constant speed; clipped to +-10 s), d_T T's distance to its stop line (where it must stop to yield;
      the conflict point minus 3 m without one), d_I I's distance to the conflict point (m), v the speeds
      (m/s): what a driver sees.  T's distance is measured to its line, not to the conflict point, because
      where lines stand differs between maps (2-23 m before the conflict point on the INTERACTION
      roundabouts): with the distance to the conflict point the FT-trained belief predicted
      DR_CHN_Roundabout_LN at 90 % (log loss 0.46), with the distance to the line at 100 % (0.008).
      The paper approximates p_Iy by the TTC gap alone (b_gap = 1 on TTCs, eq.
      probability_approximation) and lists it among the unknowns to learn.  ``belief_a_interacting``
      weighs I's acceleration (m/s^2, clipped to +-3, the slope of its speed over the window): a driver sees
      the circulating car slow down to let it in;
    * ``target_zone``: where T's part of the conflict zone starts: ``line`` (its stop line, where it must
      stop to yield) or ``conflict`` (the conflict area proper, 3 m before the conflict point, as I's): a
      failed pass that stops between its line and the conflict area shares no road with I;
    * ``inertia``: state dependence of the choice (Heckman 1981): utility per m/s^2 of T's own acceleration (the
      slope of its speed over the window, clipped to +-3) added to V(a_p).  A driver already braking is on its
      way to yielding, one speeding up on its way to passing; switching plans costs more than the utility's
      first steps show;
    * ``noise_stakes`` (>= 0): state-dependent choice noise, the soft-max temperature
      T + noise_stakes * R with R the range of the three outcome values (contextual utility, Wilcox 2011):
      the bigger what is at stake, the bigger the noise in weighing it, so large utility differences do
      not by themselves make a driver certain;
    * ``yield_ttc``: utility per second of T's time to its conflict point (its TTC, eq. ``TTC_cal``, capped at
      ``yield_ttc_cap_s``) added to V(a_y) (:func:`ttc_yield_constant`).  Passing commits T, yielding keeps the
      choice open: a driver with seconds left before the conflict point can still go later, one about to
      reach it cannot, so the value of waiting grows with the time left (the option value of waiting, Dixit &
      Pindyck 1994).  A standing T (TTC :data:`TTC_MAX_S`) gets the cap's value: the standing start.  0: no
      such term (the model before issue 19's fourth session).
    """

    wait_weight: float = -1.0
    occupancy_weight: float = -10.0
    headway_s: float = 1.0
    wait_headway_s: float = 0.0
    belief_intercept: float = 0.0
    belief_gap: float = 1.0
    belief_d_target: float = 0.0
    belief_v_target: float = 0.0
    belief_d_interacting: float = 0.0
    belief_v_interacting: float = 0.0
    belief_a_interacting: float = 0.0
    target_zone: str = "line"
    noise_stakes: float = 0.0
    inertia: float = 0.0
    yield_ttc: float = 0.0
    yield_ttc_cap_s: float = 10.0

    def __post_init__(self) -> None:
        """Reject an unknown ``target_zone`` and a cap of the TTC yield constant that is not positive."""
        if self.target_zone not in TARGET_ZONES:
            raise ValueError(f"target_zone must be one of {TARGET_ZONES}, got {self.target_zone!r}")
        if not self.yield_ttc_cap_s > 0.0:
            raise ValueError(f"yield_ttc_cap_s must be > 0, got {self.yield_ttc_cap_s!r}")


#: Where T's part of the conflict zone starts (:class:`InteractionParameters`).
TARGET_ZONES = ("line", "conflict")
#: I's acceleration in the belief, and T's in the state dependence, are clipped to this (m/s^2).
BELIEF_ACCEL_CLIP_MPS2 = 3.0


def inertia_bonus(a_target: ArrayLike, params: InteractionParameters) -> FloatArray | float:
    """The state dependence added to V(a_p): inertia * clip(a_T, +-3) (NaN acceleration counts as 0)."""
    if params.inertia == 0.0:
        return 0.0
    a_t = np.clip(np.nan_to_num(np.asarray(a_target, dtype=float)), -BELIEF_ACCEL_CLIP_MPS2, BELIEF_ACCEL_CLIP_MPS2)
    return params.inertia * a_t


def ttc_yield_constant(ttc_target: ArrayLike, params: InteractionParameters) -> FloatArray | float:
    """The part of V(a_y) that grows with T's time to its conflict point: yield_ttc * min(TTC_T, cap).

    ``ttc_target`` as :func:`time_to_conflict` gives it (0 at or past the conflict point, :data:`TTC_MAX_S` for a
    standing T); the cap is ``params.yield_ttc_cap_s``.  0.0 (a float, nothing added) when ``yield_ttc`` is 0.
    """
    if params.yield_ttc == 0.0:
        return 0.0
    return params.yield_ttc * np.minimum(np.asarray(ttc_target, dtype=float), params.yield_ttc_cap_s)


def belief_log_odds(
    t_target: ArrayLike,
    t_interacting: ArrayLike,
    d_target: ArrayLike,
    v_target: ArrayLike,
    d_interacting: ArrayLike,
    v_interacting: ArrayLike,
    params: InteractionParameters,
    a_interacting: ArrayLike = 0.0,
) -> FloatArray:
    """logit(p_Iy) of the interactive model's belief (see :class:`InteractionParameters`); ``a_interacting``
    I's acceleration (m/s^2; NaN counts as 0)."""
    gap = np.clip(np.asarray(t_interacting, dtype=float) - np.asarray(t_target, dtype=float),
                  -BELIEF_GAP_CLIP_S, BELIEF_GAP_CLIP_S)
    a_i = np.clip(np.nan_to_num(np.asarray(a_interacting, dtype=float)), -BELIEF_ACCEL_CLIP_MPS2,
                  BELIEF_ACCEL_CLIP_MPS2)
    return (params.belief_intercept + params.belief_gap * gap
            + params.belief_d_target * np.asarray(d_target, dtype=float) / BELIEF_DIST_SCALE_M
            + params.belief_v_target * np.asarray(v_target, dtype=float) / BELIEF_SPEED_SCALE_MPS
            + params.belief_d_interacting * np.asarray(d_interacting, dtype=float) / BELIEF_DIST_SCALE_M
            + params.belief_v_interacting * np.asarray(v_interacting, dtype=float) / BELIEF_SPEED_SCALE_MPS
            + params.belief_a_interacting * a_i)


def belief_interacting_yields(
    t_target: ArrayLike,
    t_interacting: ArrayLike,
    d_target: ArrayLike,
    v_target: ArrayLike,
    d_interacting: ArrayLike,
    v_interacting: ArrayLike,
    params: InteractionParameters,
) -> FloatArray:
    """p_Iy of the interactive model's belief: sigmoid of :func:`belief_log_odds`; always in (0, 1)."""
    return expit(belief_log_odds(t_target, t_interacting, d_target, v_target, d_interacting, v_interacting, params))


@dataclass(frozen=True)
class ZoneTimes:
    """When T and I enter and leave the conflict zone (s from now, capped at the lookahead ``lookahead_s``).

    ``target_*`` along T's passing optimum, ``brake_*`` along its commit-then-brake trajectory,
    ``interacting_*`` for I at constant speed (:func:`cpt_predictor.utility.outcomes.pair_outcomes`).
    """

    target_in: FloatArray
    target_out: FloatArray
    brake_in: FloatArray
    brake_out: FloatArray
    interacting_in: FloatArray
    interacting_out: FloatArray
    lookahead_s: FloatArray | float
    #: when T enters the conflict area proper (3 m before the conflict point) along the two trajectories
    #: (``target_zone: conflict``; None: not computed)
    target_conflict_in: FloatArray | None = None
    brake_conflict_in: FloatArray | None = None

    def for_target_zone(self, target_zone: str) -> ZoneTimes:
        """These times with T's zone starting where ``target_zone`` says (``line``: as they are)."""
        if target_zone == "line":
            return self
        if self.target_conflict_in is None or self.brake_conflict_in is None:
            raise ValueError("target_zone 'conflict' needs the conflict-area entry times (recompute the inputs)")
        return replace(self, target_in=self.target_conflict_in, brake_in=self.brake_conflict_in)


def shared_zone_time(t_in: ArrayLike, t_out: ArrayLike, zones: ZoneTimes, headway_s: float) -> FloatArray:
    """Seconds T spends in the zone ([t_in, t_out]) within ``headway_s`` of I's zone time (0 if T never enters)."""
    t_in, t_out = np.asarray(t_in, dtype=float), np.asarray(t_out, dtype=float)
    lo = np.maximum(t_in, zones.interacting_in - headway_s)
    hi = np.minimum(t_out, zones.interacting_out + headway_s)
    return np.where(t_in < zones.lookahead_s, np.maximum(hi - lo, 0.0), 0.0)


def waiting_time(zones: ZoneTimes, wait_headway_s: float) -> FloatArray:
    """How long yielding holds T back: from its arrival at its bound until I has left the zone plus the headway."""
    return np.clip(zones.interacting_out + wait_headway_s - zones.target_in, 0.0, zones.lookahead_s)


@dataclass(frozen=True)
class OutcomeUtilities:
    """The three outcome utilities of the interactive model (utility units)."""

    pass_yield: FloatArray  # T passes, I yields: the free-driving optimum
    pass_noyield: FloatArray  # T set off, I does not yield: the better of braking after t_r or carrying on
    yield_: FloatArray  # T lets I go first: the held-back optimum and its wait


def interactive_outcome_utilities(
    u_pass: ArrayLike,
    u_yield_path: ArrayLike,
    u_brake_path: ArrayLike,
    zones: ZoneTimes,
    params: InteractionParameters,
) -> OutcomeUtilities:
    """u(pass | I yields), u(pass | I does not yield), u(yield) of the interactive model.

    With wait = :func:`waiting_time` and the zone-sharing times of :func:`shared_zone_time`:
    u_y = u(xi_T,y) + w_wait wait;  u_ny = max(u(xi_T,brake) + w_wait wait + w_occ shared_brake,
    u(xi*_T,p) + w_occ shared_pass);  u_py = u(xi*_T,p)  (see :mod:`cpt_predictor.utility.outcomes`).
    A failed pass that clears the zone a headway before I arrives shares nothing: it is the passing outcome.
    The wait runs from T's arrival at its line whatever ``params.target_zone``; only the shared time of the
    two passing trajectories counts from where T's zone starts (:meth:`ZoneTimes.for_target_zone`).
    """
    u_pass = np.asarray(u_pass, dtype=float)
    wait = params.wait_weight * waiting_time(zones, params.wait_headway_s)
    zones = zones.for_target_zone(params.target_zone)
    shared_brake = shared_zone_time(zones.brake_in, zones.brake_out, zones, params.headway_s)
    shared_pass = shared_zone_time(zones.target_in, zones.target_out, zones, params.headway_s)
    brake = np.asarray(u_brake_path, dtype=float) + wait + params.occupancy_weight * shared_brake
    carry_on = u_pass + params.occupancy_weight * shared_pass
    return OutcomeUtilities(
        pass_yield=u_pass,
        pass_noyield=np.maximum(brake, carry_on),
        yield_=np.asarray(u_yield_path, dtype=float) + wait,
    )


def outcome_value_range(u_pass_yield: ArrayLike, u_pass_noyield: ArrayLike, u_yield: ArrayLike,
                        params: CptParameters, reference: ArrayLike = 0.0) -> FloatArray:
    """R = max - min of the three outcome values v(u - r): what is at stake in the choice (Wilcox 2011)."""
    r = np.asarray(reference, dtype=float)
    v = [value(np.asarray(u, dtype=float) - r, params.u0, params.alpha, params.beta, params.lam)
         for u in (u_pass_yield, u_pass_noyield, u_yield)]
    return np.maximum(np.maximum(v[0], v[1]), v[2]) - np.minimum(np.minimum(v[0], v[1]), v[2])


def decision_temperature(params: CptParameters, noise_stakes: float, stakes: ArrayLike) -> FloatArray | float:
    """The soft-max temperature T + noise_stakes * R (state-dependent noise; T alone for noise_stakes 0)."""
    if noise_stakes == 0.0:
        return params.temperature
    return params.temperature + noise_stakes * np.asarray(stakes, dtype=float)


def decide_outcomes(
    u_pass_yield: ArrayLike,
    u_pass_noyield: ArrayLike,
    u_yield: ArrayLike,
    p_iy: ArrayLike,
    params: CptParameters,
    reference: ArrayLike = 0.0,
    noise_stakes: float = 0.0,
    pass_bonus: ArrayLike = 0.0,
    yield_bonus: ArrayLike = 0.0,
) -> PassYieldDecision:
    """Pr(a_p) with the alternative-specific constant and outcomes measured from ``reference``.

    V(a_p) = V{(u_py - r, p_Iy), (u_ny - r, 1 - p_Iy)} (rank-dependent, eq. CPT), V(a_y) = v(u_y - r) + ASC_y,
    Pr(a_p) = lapse / 2 + (1 - lapse) sigmoid((V(a_p) - V(a_y)) / T') (Train 2009, section 2.5, for the
    constant), T' = T + noise_stakes * R (:func:`decision_temperature`, :func:`outcome_value_range`).  The
    interactive model's reference r is the free-driving utility u(xi*_T,p): outcomes are gains or losses
    against driving on as if alone (the status quo), so the value function's u0 is an offset from it.
    ``pass_bonus`` is added to V(a_p) (the state dependence of :class:`InteractionParameters`, ``inertia``),
    ``yield_bonus`` to V(a_y) (its TTC yield constant, :func:`ttc_yield_constant`).
    """
    r = np.asarray(reference, dtype=float)
    p = np.clip(np.asarray(p_iy, dtype=float), 0.0, 1.0)
    v_p = two_outcome_value(np.asarray(u_pass_yield, dtype=float) - r, np.asarray(u_pass_noyield, dtype=float) - r,
                            p, params.u0, params.alpha, params.beta, params.lam, params.gamma, params.delta)
    v_p = v_p + np.asarray(pass_bonus, dtype=float)
    v_y = value(np.asarray(u_yield, dtype=float) - r, params.u0, params.alpha, params.beta, params.lam)
    v_y = v_y + params.asc_yield
    if np.any(np.asarray(yield_bonus) != 0.0):  # nothing added without one: -0.0 stays -0.0, the bytes unchanged
        v_y = v_y + np.asarray(yield_bonus, dtype=float)
    stakes = outcome_value_range(u_pass_yield, u_pass_noyield, u_yield, params, r) if noise_stakes else 0.0
    p_pass = prob_pass_from_values(v_p, v_y, decision_temperature(params, noise_stakes, stakes), params.lapse)
    return PassYieldDecision(p_pass=p_pass, v_pass=v_p, v_yield=v_y,
                             p_interacting_yields=np.broadcast_to(p, np.shape(p_pass)))

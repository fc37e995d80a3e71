"""Step 2 of the paper's hierarchical learning: the CPT parameters by nonlinear logistic regression.

With the utilities and p_Iy of every labelled frame fixed (:class:`~cpt_predictor.pair.pair_model.PairInputs`),
the parameters minimise the binary cross-entropy of Pr(a_p) (eqs. regression, optimal_al_gamma;
docs/model.md, point 3: the printed log(1 - Pr(a_y)) for yield labels is read as the ordinary
log Pr(a_y)).  The paper fits alpha and gamma only (the default, ``PAPER_FREE``); the full CPT
(beta, lambda, delta, u0, temperature as well) is ``FULL_FREE``.

Each parameter is optimised within its range by L-BFGS-B (scipy.optimize) from several starts.
gamma and delta are bounded below by 0.28: under that the weighting function of
eq. functional_form_w stops being monotone (Tversky & Kahneman 1992), which the theory rules out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.optimize import minimize

from cpt_predictor.model.decision import CptParameters, InteractionParameters
from cpt_predictor.pair.pair_model import PairInputs, predict_from_inputs

PAPER_FREE = ("alpha", "gamma")
EUT_FREE: tuple[str, ...] = ()
FULL_FREE = ("alpha", "beta", "lam", "gamma", "delta", "u0", "temperature")

#: Optimisation bounds per parameter (u0 is bounded by the range of the utilities instead).
BOUNDS: dict[str, tuple[float, float]] = {
    "alpha": (0.05, 1.0),
    "beta": (0.05, 1.0),
    "lam": (1.0, 10.0),
    "gamma": (0.28, 1.0),
    "delta": (0.28, 1.0),
    "temperature": (0.05, 100.0),
}


@dataclass(frozen=True)
class CptFit:
    """The fitted parameters and how the fit went."""

    params: CptParameters
    loss: float
    n_frames: int
    converged: bool
    message: str


def mean_log_loss(inputs: PairInputs, label_pass: np.ndarray, cpt: CptParameters,
                  interaction: InteractionParameters | None = None) -> float:
    """Mean binary cross-entropy of Pr(a_p), eq. regression (computed from the soft-max margin, stably);
    ``interaction``: the interactive model's (None: the paper's).  With a lapse rate the loss is that of
    lapse / 2 + (1 - lapse) sigmoid(margin); the margin divides by the decision's temperature (with the
    interactive model's state-dependent noise)."""
    from cpt_predictor.model.decision import decision_temperature, outcome_value_range

    pred = predict_from_inputs(inputs, cpt, interaction)
    temperature = cpt.temperature
    if interaction is not None and interaction.noise_stakes:
        stakes = outcome_value_range(pred.u_pass_yield, pred.u_pass_noyield, pred.u_yield, cpt, pred.u_pass_yield)
        temperature = decision_temperature(cpt, interaction.noise_stakes, stakes)
    return cross_entropy((pred.v_pass - pred.v_yield) / temperature, label_pass, cpt.lapse)


def cross_entropy(margin: np.ndarray, label_pass: np.ndarray, lapse: float = 0.0) -> float:
    """Mean binary cross-entropy of lapse / 2 + (1 - lapse) sigmoid(margin) against the labels, computed stably."""
    y = np.asarray(label_pass, dtype=bool)
    # -log sigmoid(m) = log(1 + exp(-m)); -log(1 - sigmoid(m)) = log(1 + exp(m))
    nll = np.where(y, np.logaddexp(0.0, -margin), np.logaddexp(0.0, margin))
    if lapse:
        nll = -np.logaddexp(np.log(0.5 * lapse), np.log1p(-lapse) - nll)
    return float(np.mean(nll))


#: Bounds of the TTC yield constant's slope in logit units per second (:func:`fit_ttc_yield_slope`).
TTC_YIELD_SLOPE_BOUNDS = (-1.0, 1.0)


def fit_ttc_yield_slope(margin: np.ndarray, ttc_target: np.ndarray, label_pass: np.ndarray, lapse: float = 0.0,
                        cap_s: float = 10.0) -> float:
    """b, the slope of the TTC yield constant fitted with everything else fixed (a post-fit step, like the lapse).

    ``margin`` = (V(a_p) - V(a_y)) / T of frames predicted without the term (``interaction.yield_ttc`` 0);
    b minimises the mean cross-entropy (:func:`cross_entropy`) of lapse / 2 + (1 - lapse)
    sigmoid(margin - b min(TTC_T, cap_s)) on the frames, within :data:`TTC_YIELD_SLOPE_BOUNDS` (a convex
    problem in b: a bounded scalar minimisation finds it).  In logit units per second: the model file's
    ``interaction.yield_ttc`` is b T (utility units, :func:`~cpt_predictor.model.decision.ttc_yield_constant`).
    """
    from scipy.optimize import minimize_scalar

    m = np.asarray(margin, dtype=float)
    tau = np.minimum(np.asarray(ttc_target, dtype=float), cap_s)
    y = np.asarray(label_pass, dtype=bool)
    if not (m.shape == tau.shape == y.shape) or m.size == 0:
        raise ValueError(f"margin, ttc_target and label_pass must be non-empty and of one shape, got "
                         f"{m.shape}, {tau.shape}, {y.shape}")
    res = minimize_scalar(lambda b: cross_entropy(m - b * tau, y, lapse), bounds=TTC_YIELD_SLOPE_BOUNDS,
                          method="bounded", options={"xatol": 1e-7})
    return float(res.x)


def fit_cpt(
    inputs: PairInputs,
    label_pass: np.ndarray,
    base: CptParameters | None = None,
    free: tuple[str, ...] = PAPER_FREE,
    starts: int = 4,
    seed: int = 0,
) -> CptFit:
    """Minimise :func:`mean_log_loss` over the ``free`` parameters; the others stay at ``base``.

    ``base`` defaults to the paper's setting (u0 = 0, beta = delta = lambda = 1, T = 1).  With
    ``free = ()`` nothing is optimised and the fit reports the loss of ``base`` (used for EUT).
    """
    base = base or CptParameters()
    y = np.asarray(label_pass, dtype=bool)
    if len(y) != len(inputs.p_interacting_yields):
        raise ValueError(f"{len(y)} labels for {len(inputs.p_interacting_yields)} frames")
    if len(y) == 0:
        raise ValueError("cannot fit the CPT parameters on zero frames")
    unknown = [k for k in free if k not in FULL_FREE]
    if unknown:
        raise ValueError(f"unknown CPT parameter {unknown[0]!r}; free parameters are drawn from {FULL_FREE}")
    if not free:
        return CptFit(base, mean_log_loss(inputs, y, base), len(y), True, "no free parameters")

    u_all = np.concatenate([inputs.u_pass_yield, inputs.u_pass_noyield, inputs.u_yield])
    bounds = [BOUNDS.get(k, (float(np.min(u_all)), float(np.max(u_all)))) for k in free]

    def params_of(x: np.ndarray) -> CptParameters:
        return replace(base, **{k: float(v) for k, v in zip(free, x, strict=True)})

    def objective(x: np.ndarray) -> float:
        return mean_log_loss(inputs, y, params_of(x))

    rng = np.random.default_rng(seed)
    x0s = [np.array([float(getattr(base, k)) for k in free])]
    x0s[0] = np.clip(x0s[0], [b[0] for b in bounds], [b[1] for b in bounds])
    x0s += [np.array([rng.uniform(lo, hi) for lo, hi in bounds]) for _ in range(max(0, starts - 1))]
    best = None
    for x0 in x0s:
        res = minimize(objective, x0, method="L-BFGS-B", bounds=bounds)
        if best is None or res.fun < best.fun:
            best = res
    assert best is not None
    return CptFit(params_of(best.x), float(best.fun), len(y), bool(best.success), str(best.message))


# --- the interactive model: CPT parameters, the ASC, the interaction weights and the belief, jointly ------

#: The interactive model's parameters fitted by default: the interaction weights, the belief model, the
#: ASC and the temperature (stage 1, expected utility), then alpha, gamma and delta (stage 2).
BELIEF_FREE = ("belief_intercept", "belief_gap", "belief_d_target", "belief_v_target", "belief_d_interacting",
               "belief_v_interacting")
#: The belief's coefficient on I's acceleration (a variant's extra free parameter, :func:`variant_stages`).
BELIEF_ACCEL = "belief_a_interacting"
ALL_BELIEF = (*BELIEF_FREE, BELIEF_ACCEL)
INTERACTION_FREE = ("wait_weight", "occupancy_weight", "headway_s", "wait_headway_s", *BELIEF_FREE)
INTERACTIVE_EUT_FREE = (*INTERACTION_FREE, "asc_yield", "temperature")
INTERACTIVE_CPT_FREE = (*INTERACTIVE_EUT_FREE, "alpha", "beta", "gamma", "delta", "u0")

#: Bounds of the interactive model's parameters (utility units, seconds, belief log-odds).
INTERACTIVE_BOUNDS: dict[str, tuple[float, float]] = {
    **BOUNDS,
    "temperature": (0.05, 1000.0),
    "u0": (-200.0, 200.0),
    "asc_yield": (-1000.0, 1000.0),
    "wait_weight": (-200.0, 0.0),
    "occupancy_weight": (-1000.0, 0.0),
    "headway_s": (0.0, 10.0),
    "wait_headway_s": (-5.0, 10.0),
    **{k: (-100.0, 100.0) for k in ALL_BELIEF},
    "lapse": (1e-6, 0.2),
    "noise_stakes": (0.0, 2.0),
    "inertia": (-200.0, 200.0),
    "yield_ttc": (-100.0, 100.0),
}


#: Standard deviation of the belief coefficients' Gaussian prior (see :func:`fit_interactive`).
BELIEF_PRIOR_SD = 2.0
#: Standard deviation of the inverse temperature's Gaussian prior (see :func:`fit_interactive`).
SCALE_PRIOR_SD = 0.5

#: The second start of a stage that frees the CPT shape (inside the range, inverse-S weighting).
_SHAPE_START = {"alpha": 0.8, "beta": 0.8, "gamma": 0.7, "delta": 0.7}


@dataclass(frozen=True)
class InteractiveFit:
    """The fitted CPT and interaction parameters of the interactive model, and how the fit went."""

    params: CptParameters
    interaction: InteractionParameters
    loss: float
    n_frames: int
    converged: bool
    message: str


def belief_prior_penalty(values: np.ndarray, names: Sequence[str], n_frames: int, sd: float | None) -> float:
    """The Gaussian prior of the belief's coefficients among ``names`` around the default (the paper's TTC-like)
    belief, as a term of the mean log loss: sum ((b - b_prior) / sd)^2 / (2 n_frames); 0 without ``sd``."""
    idx = [i for i, k in enumerate(names) if k in ALL_BELIEF]
    if not sd or not idx:
        return 0.0
    prior = np.array([float(getattr(InteractionParameters(), names[i])) for i in idx])
    return 0.5 / (n_frames * sd**2) * float(np.sum((np.asarray(values)[idx] - prior) ** 2))


def fit_interactive(
    inputs: PairInputs,
    label_pass: np.ndarray,
    base: CptParameters | None = None,
    interaction: InteractionParameters | None = None,
    stages: tuple[tuple[str, ...], ...] = (INTERACTIVE_EUT_FREE, INTERACTIVE_CPT_FREE),
    max_iter: int = 400,
    start_belief: bool = True,
    belief_prior_sd: float | None = BELIEF_PRIOR_SD,
    scale_prior_sd: float | None = SCALE_PRIOR_SD,
    exit_probability: np.ndarray | None = None,
    exit_in_belief: bool = False,
) -> InteractiveFit:
    """Minimise :func:`mean_log_loss` by L-BFGS-B, stage by stage, each from the previous optimum.

    Parameters named in a stage are free (CPT ones from :class:`CptParameters`, the others from
    :class:`InteractionParameters`); the rest stay at ``base`` / ``interaction``.  The default stages fit
    expected utility first, then the CPT curvature and weighting from there.  With ``start_belief`` the
    belief's coefficients start from :func:`fit_belief` (the rational-expectations belief).
    ``belief_prior_sd``: a Gaussian prior on the belief's coefficients around the paper's TTC-like belief
    (b_gap = 1, the others 0) with this standard deviation (log-odds per scaled unit), i.e. the mean log loss
    plus sum ((b - b_prior) / sd)^2 / (2 n_frames): it keeps fits on a few pairs from the overconfident
    extremes and vanishes on large data sets; ``None``: maximum likelihood.  ``scale_prior_sd``: a Gaussian
    prior N(0, sd^2) on the inverse temperature 1 / T (log-odds per utility unit), likewise divided by the
    frames: a few pairs are often perfectly separable, and without it 1 / T runs off to make every
    prediction 0 or 1 (on 10 training pairs: log loss 2.6 on the other pairs).

    The objective and its exact gradient come from :func:`cpt_predictor.pair.loss_graph.interactive_loss`.
    ``exit_probability`` with ``exit_in_belief``: the belief is q + (1 - q) p_Iy (the route model folded into
    the belief, :mod:`cpt_predictor.model.route`).
    """
    from cpt_predictor.pair.loss_graph import interactive_loss

    cpt = base or CptParameters()
    inter = interaction or InteractionParameters()
    y = np.asarray(label_pass, dtype=bool)
    if len(y) != len(inputs.u_yield):
        raise ValueError(f"{len(y)} labels for {len(inputs.u_yield)} frames")
    if len(y) == 0:
        raise ValueError("cannot fit the interactive model on zero frames")
    if start_belief:
        free_belief = tuple(k for k in ALL_BELIEF if any(k in st for st in stages))
        inter = fit_belief(inputs, y, inter, free_belief, belief_prior_sd)
    inter_names = {f.name for f in fields(InteractionParameters)}
    cpt_names = {f.name for f in fields(CptParameters)} - {"weighting"}
    for stage in stages:
        unknown = [k for k in stage if k not in inter_names | cpt_names]
        if unknown:
            raise ValueError(f"unknown parameter {unknown[0]!r} of the interactive model")
    res = None
    for stage in stages:
        bounds = [INTERACTIVE_BOUNDS[k] for k in stage]

        def split(x: np.ndarray, stage: tuple[str, ...] = stage, cpt: CptParameters = cpt,
                  inter: InteractionParameters = inter) -> tuple[CptParameters, InteractionParameters]:
            vals = dict(zip(stage, (float(v) for v in x), strict=True))
            return (replace(cpt, **{k: v for k, v in vals.items() if k in cpt_names}),
                    replace(inter, **{k: v for k, v in vals.items() if k in inter_names}))

        t_idx = stage.index("temperature") if (scale_prior_sd and "temperature" in stage) else -1
        t_w = 0.5 / (len(y) * float(scale_prior_sd or 1.0) ** 2)

        def penalty(x, names, ti=t_idx, tw=t_w):
            out = 0.0
            if belief_prior_sd:
                default = InteractionParameters()
                for i, k in enumerate(names):
                    if k in ALL_BELIEF:
                        out = out + (x[i] - float(getattr(default, k))) ** 2 * (0.5 / (len(y) * belief_prior_sd**2))
            if ti >= 0:  # the inverse temperature's prior
                out = out + tw / x[ti] ** 2
            return out

        objective = interactive_loss(inputs, y, stage, cpt, inter, exit_probability, exit_in_belief, penalty)
        x0 = np.array([float(getattr(cpt if k in cpt_names else inter, k)) for k in stage])
        starts = [x0]
        if any(k in _SHAPE_START for k in stage):
            # the EUT optimum sits on the bound alpha = gamma = ... = 1, where L-BFGS-B can stop at once:
            # also start from inside the CPT range and keep the better optimum
            starts.append(np.array([_SHAPE_START.get(k, v) for k, v in zip(stage, x0, strict=True)]))
        res = None
        for start in starts:
            start = np.clip(start, [b[0] for b in bounds], [b[1] for b in bounds])
            r = minimize(objective, start, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": max_iter})
            if res is None or r.fun < res.fun:
                res = r
        cpt, inter = split(res.x)
    assert res is not None
    return InteractiveFit(cpt, inter, float(res.fun), len(y), bool(res.success), str(res.message))


def fit_belief(inputs: PairInputs, label_pass: np.ndarray, interaction: InteractionParameters,
               free: tuple[str, ...] = BELIEF_FREE, prior_sd: float | None = None) -> InteractionParameters:
    """The belief's coefficients by logistic regression of who went first: p_Iy = Pr(T passes first).

    I lets T go first exactly when T passes, so a driver whose belief matches the traffic it meets (rational
    expectations) has this p_Iy.  The interactive model's fit starts from it.  ``prior_sd``: as in
    :func:`fit_interactive`.
    """
    if not free:
        return interaction
    y = np.asarray(label_pass, dtype=bool)
    names = list(free)

    def loss(x: np.ndarray) -> float:
        inter = replace(interaction, **dict(zip(names, (float(v) for v in x), strict=True)))
        return cross_entropy(inputs.belief_log_odds(inter), y) + belief_prior_penalty(x, names, len(y), prior_sd)

    x0 = np.array([float(getattr(interaction, k)) for k in names])
    res = minimize(loss, x0, method="L-BFGS-B", bounds=[INTERACTIVE_BOUNDS[k] for k in names])
    return replace(interaction, **dict(zip(names, (float(v) for v in res.x), strict=True)))

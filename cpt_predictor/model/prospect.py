"""Cumulative Prospect Theory: value, probability weighting, decision weights, prospect values.

Equations follow Sun, Zhan, Hu & Tomizuka (ITSC 2019), section II, which restates
Tversky & Kahneman (1992).  Equation labels are those of the paper's LaTeX source.

Every function is vectorized with numpy: a prospect of ``m`` outcomes is given by arrays
``u`` (utilities) and ``p`` (probabilities) whose last axis has length ``m``; leading axes
index independent prospects (e.g. many vehicle pairs at once).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def expit(x: ArrayLike) -> FloatArray:
    """The logistic function 1 / (1 + exp(-x)), elementwise (``scipy.special.expit``'s formula in numpy).

    Finite or infinite inputs never give NaN (an overflowing exp(-x) gives exactly 0); a NaN stays NaN.
    numpy's own: importing ``scipy.special`` costs a ``predict`` process ~0.3 s.
    """
    x = np.asarray(x, dtype=float)
    with np.errstate(over="ignore"):
        out = 1.0 / (1.0 + np.exp(-x))
    return out[()] if out.ndim == 0 else out


def value(
    u: ArrayLike,
    u0: float = 0.0,
    alpha: float = 1.0,
    beta: float = 1.0,
    lam: float = 1.0,
) -> FloatArray:
    """CPT value function v(u), eq. ``functional_form_v``.

    v(u) = (u - u0)^alpha            if u >= u0   (gains)
    v(u) = -lambda (u0 - u)^beta     if u <  u0   (losses)

    Concave for gains and convex for losses when alpha, beta < 1; steeper for losses when
    lambda > 1.  Computed without raising a negative base to a fractional power, so it is
    finite for every finite ``u``.
    """
    u = np.asarray(u, dtype=float)
    gain = np.maximum(u - u0, 0.0)
    loss = np.maximum(u0 - u, 0.0)
    return gain**alpha - lam * loss**beta


def weight(p: ArrayLike, gamma: float) -> FloatArray:
    """Probability weighting w(p) = p^g / (p^g + (1-p)^g)^(1/g), eq. ``functional_form_w``.

    The same form serves w+ (exponent gamma) and w- (exponent delta).  w(0) = 0, w(1) = 1,
    strictly increasing for 0.28 < g <= 1; inverse-S for g < 1 (small probabilities
    over-weighted, large ones under-weighted); the identity for g = 1.  ``p`` is clipped to
    [0, 1] so that rounding in cumulative sums cannot produce NaN.
    """
    p = np.clip(np.asarray(p, dtype=float), 0.0, 1.0)
    pg = p**gamma
    qg = (1.0 - p) ** gamma
    return pg / (pg + qg) ** (1.0 / gamma)


def decision_weights(
    u: ArrayLike,
    p: ArrayLike,
    u0: float = 0.0,
    gamma: float = 1.0,
    delta: float = 1.0,
) -> FloatArray:
    """Rank-dependent decision weights pi_j, eqs. ``decision_weight_1`` .. ``decision_weight_3``.

    Outcomes are ranked by utility.  A gain (u_j >= u0) gets the weight of the decumulative
    probability of doing at least as well,

        pi+_j = w+(P[u >= u_j]) - w+(P[u > u_j]),

    and a loss (u_j < u0) the weight of the cumulative probability of doing at least as badly,

        pi-_j = w-(P[u <= u_j]) - w-(P[u < u_j]),

    which is the paper's eqs. 4-6 with gains ordered from the best outcome and losses from the
    worst (Tversky & Kahneman 1992).  Returns weights aligned with the *input* order of ``u``.
    Probabilities are normalised to sum to 1.  For an all-gain (or all-loss) prospect the
    weights sum to 1; with gamma = delta = 1 they equal ``p``.
    """
    u = np.asarray(u, dtype=float)
    p = np.broadcast_to(np.asarray(p, dtype=float), u.shape)
    order = np.argsort(u, axis=-1, kind="stable")
    u_s = np.take_along_axis(u, order, axis=-1)
    p_s = np.take_along_axis(p, order, axis=-1)

    # Normalise so that the extreme cumulative sums are exactly 1: near p = 1 the weighting
    # function is steep (1 - w ~ (1 - p)^gamma), so a rounding error of 1e-16 in a sum of
    # probabilities would otherwise move a weight by ~1e-8.
    at_least = np.flip(np.cumsum(np.flip(p_s, axis=-1), axis=-1), axis=-1)  # P[u >= u_j]
    at_most = np.cumsum(p_s, axis=-1)  # P[u <= u_j]
    # Shifted copies (not differences) so that the weights telescope exactly.
    zero = np.zeros_like(p_s[..., :1])
    better = np.concatenate([at_least[..., 1:], zero], axis=-1)  # P[u > u_j]
    worse = np.concatenate([zero, at_most[..., :-1]], axis=-1)  # P[u < u_j]
    top, bottom = at_least[..., :1], at_most[..., -1:]
    at_least, better = (x / np.where(top > 0.0, top, 1.0) for x in (at_least, better))
    at_most, worse = (x / np.where(bottom > 0.0, bottom, 1.0) for x in (at_most, worse))

    pi_gain = weight(at_least, gamma) - weight(better, gamma)
    pi_loss = weight(at_most, delta) - weight(worse, delta)
    pi_s = np.where(u_s >= u0, pi_gain, pi_loss)

    pi = np.empty_like(pi_s)
    np.put_along_axis(pi, order, pi_s, axis=-1)
    return pi


def prospect_value(
    u: ArrayLike,
    p: ArrayLike,
    u0: float = 0.0,
    alpha: float = 1.0,
    beta: float = 1.0,
    lam: float = 1.0,
    gamma: float = 1.0,
    delta: float = 1.0,
) -> FloatArray:
    """CPT value of a prospect, V(P) = sum_j v(u_j) pi_j, eq. ``CPT``.

    Gains are weighted with w+ (gamma), losses with w- (delta); see :func:`decision_weights`.
    """
    v = value(u, u0, alpha, beta, lam)
    return np.sum(v * decision_weights(u, p, u0, gamma, delta), axis=-1)


def expected_utility(u: ArrayLike, p: ArrayLike) -> FloatArray:
    """Expected utility U(P) = sum_j u_j p_j, eq. ``expected_utility``.

    The special case of :func:`prospect_value` with u0 = 0 and
    alpha = beta = gamma = delta = lambda = 1.
    """
    u = np.asarray(u, dtype=float)
    return np.sum(u * np.asarray(p, dtype=float), axis=-1)


def two_outcome_value(
    u1: ArrayLike,
    u2: ArrayLike,
    p1: ArrayLike,
    u0: float = 0.0,
    alpha: float = 1.0,
    beta: float = 1.0,
    lam: float = 1.0,
    gamma: float = 1.0,
    delta: float = 1.0,
) -> FloatArray:
    """V of the prospect {(u1, p1), (u2, 1 - p1)}, eq. ``CPT``: :func:`prospect_value` in closed form.

    With the better outcome h (probability p_h) and the worse one l (eqs. decision_weight_1..3):

    * both gains:  V = v(h) w+(p_h) + v(l) (1 - w+(p_h))
    * both losses: V = v(l) w-(1 - p_h) + v(h) (1 - w-(1 - p_h))
    * mixed:       V = v(h) w+(p_h) + v(l) w-(1 - p_h)

    The same numbers as :func:`prospect_value` (tested), several times faster on large batches: the
    trainer evaluates it thousands of times.
    """
    a, b = np.broadcast_arrays(np.asarray(u1, dtype=float), np.asarray(u2, dtype=float))
    p = np.clip(np.broadcast_to(np.asarray(p1, dtype=float), a.shape), 0.0, 1.0)
    first_better = a >= b
    hi, lo = np.where(first_better, a, b), np.where(first_better, b, a)
    p_hi = np.where(first_better, p, 1.0 - p)
    p_lo = np.where(first_better, 1.0 - p, p)  # not 1 - p_hi: that loses a p below 1e-16 (w-(p) ~ p^delta is not 0)
    v_hi, v_lo = value(hi, u0, alpha, beta, lam), value(lo, u0, alpha, beta, lam)
    w_plus = weight(p_hi, gamma)
    w_minus = weight(p_lo, delta)
    gains = v_hi * w_plus + v_lo * (1.0 - w_plus)
    losses = v_lo * w_minus + v_hi * (1.0 - w_minus)
    mixed = v_hi * w_plus + v_lo * w_minus
    return np.where(lo >= u0, gains, np.where(hi <= u0, losses, mixed))

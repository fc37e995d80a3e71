"""The route model's fit: the exit hazard (:mod:`cpt_predictor.model.route`) by maximum likelihood.

The data are the recorded vehicles on the circulating paths before the conflict point
(:class:`cpt_predictor.data.passages.RouteSamples`): every sample whose run is known to reach the conflict
point or to leave the path before it.  The exit a leaving vehicle took is the candidate exit with the
largest branch point at most :data:`TAKEN_TOLERANCE_M` past where it was last on the path; the likelihood
of a sample is that of a discrete-time competing-exits survival model (Allison 1982): at each candidate exit
up to the one taken, not taking it (1 - h_k), and taking the one it took (h_k).  A leaving vehicle whose exit
cannot be told (it left before any candidate) counts only through the exits it passed.  The gradient is
analytic (the hazard is logistic in its coefficients); a weak Gaussian prior (sd :data:`PRIOR_SD`, divided by
the number of samples) keeps a map with few samples from extremes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit

from cpt_predictor.model.route import RouteParameters, hazard_design

#: A leaving vehicle took the exit whose branch point lies at most this far (m) past where it left the path.
TAKEN_TOLERANCE_M = 3.0
#: Standard deviation of the coefficients' Gaussian prior.
PRIOR_SD = 5.0


@dataclass(frozen=True)
class RouteData:
    """The hazard's design and labels: ``design`` (N, K, C), ``at_risk`` / ``taken`` (N, K), ``leaves`` (N,)."""

    design: np.ndarray
    at_risk: np.ndarray
    taken: np.ndarray
    leaves: np.ndarray
    exit_gap: np.ndarray
    exit_cues: np.ndarray
    speed: np.ndarray

    def __len__(self) -> int:
        return int(self.leaves.shape[0])


def route_data(exit_gap: np.ndarray, exit_cues: np.ndarray, speed: np.ndarray, s_now: np.ndarray,
               leaves: np.ndarray, s_leave: np.ndarray) -> RouteData:
    """The design and the competing-exits labels of N samples: their route cues (``exit_gap``, ``exit_cues``,
    ``speed``; :func:`cpt_predictor.data.passages.route_columns`), arc lengths now, whether they leave the
    path before the conflict point and where they were last on it."""
    gap = np.asarray(exit_gap, dtype=float)
    leaves = np.asarray(leaves, dtype=bool)
    s_leave = np.asarray(s_leave, dtype=float)
    candidate = np.isfinite(gap)
    branch = gap + np.asarray(s_now, dtype=float)[:, None]  # the candidates' branch points on the path
    taken = np.zeros(gap.shape, dtype=bool)
    leaving = np.flatnonzero(leaves)
    if leaving.size:
        ok = candidate[leaving] & (branch[leaving] <= s_leave[leaving][:, None] + TAKEN_TOLERANCE_M)
        pick = np.where(ok, branch[leaving], -np.inf).argmax(axis=1)
        has = ok.any(axis=1)
        taken[leaving[has], pick[has]] = True
    # at risk: every candidate up to (and including) the one taken; all of them for a vehicle that stays
    taken_branch = np.where(taken.any(axis=1), np.where(taken, branch, -np.inf).max(axis=1), np.inf)
    unknown = leaves & ~taken.any(axis=1)  # left before any candidate: only the exits it passed
    limit = np.where(unknown, s_leave - TAKEN_TOLERANCE_M, taken_branch)
    at_risk = candidate & (branch <= limit[:, None])
    return RouteData(hazard_design(gap, exit_cues, speed), at_risk, taken, leaves.copy(), gap,
                     np.asarray(exit_cues, dtype=float), np.asarray(speed, dtype=float))


def route_nll(coef: np.ndarray, data: RouteData, prior_sd: float | None = PRIOR_SD) -> tuple[float, np.ndarray]:
    """Mean negative log-likelihood of the competing-exits model and its gradient."""
    z = data.design @ coef
    h = expit(z)
    log_h = -np.logaddexp(0.0, -z)
    log_stay = -np.logaddexp(0.0, z)
    risk_only = data.at_risk & ~data.taken
    n = max(len(data), 1)
    loss = -(np.sum(log_h[data.taken]) + np.sum(log_stay[risk_only])) / n
    # d/dz log h = 1 - h; d/dz log (1 - h) = -h
    dz = np.where(data.taken, -(1.0 - h), np.where(risk_only, h, 0.0)) / n
    grad = np.einsum("nk,nkc->c", dz, data.design)
    if prior_sd:
        loss += 0.5 * float(coef @ coef) / (n * prior_sd**2)
        grad = grad + coef / (n * prior_sd**2)
    return float(loss), grad


def fit_route(data: RouteData, fold: str = "belief", prior_sd: float | None = PRIOR_SD) -> RouteParameters:
    """The hazard's coefficients by maximum likelihood (L-BFGS with the analytic gradient)."""
    names = RouteParameters.coefficient_names()
    if len(data) == 0 or not data.at_risk.any():
        return RouteParameters(fold=fold)
    res = minimize(route_nll, np.zeros(len(names)), args=(data, prior_sd), jac=True, method="L-BFGS-B",
                   options={"maxiter": 500})
    return RouteParameters(**dict(zip(names, (float(v) for v in res.x), strict=True)), fold=fold)

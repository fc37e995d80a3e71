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

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit

from cpt_predictor.model.route import RouteParameters, hazard_design
from cpt_predictor.scene.routes import PathExit, route_features


class RouteSamples(Protocol):
    """What the fit reads of :class:`cpt_predictor.data.passages.RouteSamples`."""

    zone_id: np.ndarray
    s: np.ndarray
    d: np.ndarray
    v: np.ndarray
    leaves: np.ndarray
    s_leave: np.ndarray

    def __len__(self) -> int: ...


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


def route_columns(samples: RouteSamples, exits: Mapping[str, tuple[PathExit, ...]]) -> tuple[np.ndarray, ...]:
    """(exit_gap (N, K), exit_cues (N, 3), speed (N,)) of the samples, zone by zone (``exits``: zone id -> exits)."""
    from cpt_predictor.scene.routes import MAX_EXITS

    n = len(samples)
    gap = np.full((n, MAX_EXITS), np.inf)
    cues = np.full((n, 3), np.nan)
    for zone in np.unique(samples.zone_id):
        rows = np.flatnonzero(samples.zone_id == zone)
        f = route_features(exits.get(str(zone), ()), samples.s[rows], samples.d[rows], samples.v[rows])
        gap[rows] = f.gap
        cues[rows] = np.column_stack([f.outward, f.heading, f.between])
    return gap, cues, samples.v[:, -1].copy()


def route_data(samples: RouteSamples, exits: Mapping[str, tuple[PathExit, ...]]) -> RouteData:
    """The design and the competing-exits labels of the samples."""
    gap, cues, speed = route_columns(samples, exits)
    candidate = np.isfinite(gap)
    branch = gap + samples.s[:, -1][:, None]  # the candidates' branch points on the path
    taken = np.zeros(gap.shape, dtype=bool)
    leaving = np.flatnonzero(samples.leaves)
    if leaving.size:
        ok = candidate[leaving] & (branch[leaving] <= samples.s_leave[leaving][:, None] + TAKEN_TOLERANCE_M)
        pick = np.where(ok, branch[leaving], -np.inf).argmax(axis=1)
        has = ok.any(axis=1)
        taken[leaving[has], pick[has]] = True
    # at risk: every candidate up to (and including) the one taken; all of them for a vehicle that stays
    taken_branch = np.where(taken.any(axis=1), np.where(taken, branch, -np.inf).max(axis=1), np.inf)
    unknown = samples.leaves & ~taken.any(axis=1)  # left before any candidate: only the exits it passed
    limit = np.where(unknown, samples.s_leave - TAKEN_TOLERANCE_M, taken_branch)
    at_risk = candidate & (branch <= limit[:, None])
    return RouteData(hazard_design(gap, cues, speed), at_risk, taken, samples.leaves.copy(), gap, cues, speed)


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

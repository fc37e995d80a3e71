"""The interacting vehicle's route: the probability that it leaves its path before the conflict point.

A circulating vehicle I that takes an exit (or turns off) before the conflict point never contests it: for
the target T it is as good as one that yields.  Its route is uncertain until it commits, and T reads the
same cues a model can: where the exits are and how I moves relative to them (the map-derived features of
:func:`cpt_predictor.scene.routes.route_features`).

The model is a discrete-time hazard over the exits ahead of I (Allison 1982, the logistic form of a
competing-exits survival model): I passes the candidate exits in order, and at exit k, if it has not left
before, it takes it with probability

    h_k = sigmoid(c_0 + c_gap g_k / 10 + c_v v_I / 5
                  + [k nearest] (c_near + c_out o / 2 + c_head psi / 0.2 + c_between b + c_div [b defined]
                                 + c_passed max(-g_k, 0) / 5))

with g_k the distance (m, clipped to [-8, 40]) to exit k's branch point, and the lateral cues of the nearest
exit: I's offset toward its side o (m), its lateral heading toward it psi (rad), and its position between
the exit's centerline (0) and the path (1), b (clipped to [-1, 2]; 0 while undefined).  So

    q = P(I leaves before the conflict point) = 1 - prod_k (1 - h_k),        (no exit ahead: q = 0)

fitted by maximum likelihood on every sample of the recorded vehicles on the circulating paths
(:func:`cpt_predictor.pair.route_fit.fit_route`).  The prediction folds q in (:func:`fold_route`), one of two
ways (``fold``): ``belief``, the target's belief that I does not take the conflict point before it is
q + (1 - q) p_Iy (an I that leaves counts like one that yields, in what T expects; the decision is fitted with
it); ``outcome``, Pr(T first) = q + (1 - q) Pr(a_p) (T goes first if I leaves, or if it stays and T passes).
On the evaluation's frames, whose I did reach the conflict point, the outcome fold costs what q puts on
the exit (docs/evaluation.md): the belief fold is the shipped one.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Candidate exits per vehicle (the nearest ones ahead; :func:`cpt_predictor.scene.routes.route_features`).
MAX_EXITS = 4
#: Scales and clips of the hazard's inputs (m, m/s, m, rad).
GAP_SCALE_M = 10.0
GAP_CLIP_M = (-8.0, 40.0)
SPEED_SCALE_MPS = 5.0
OUTWARD_SCALE_M = 2.0
HEADING_SCALE_RAD = 0.2
BETWEEN_CLIP = (-1.0, 2.0)
PASSED_SCALE_M = 5.0
#: How q enters the prediction (:class:`RouteParameters`).
ROUTE_FOLDS = ("belief", "outcome")
#: The columns of the route cues (``exit_cues``): outward offset, lateral heading, position between.
CUE_COLUMNS = ("outward", "heading", "between")


@dataclass(frozen=True)
class RouteParameters:
    """The exit hazard's coefficients (see the module docstring) and whether T's belief uses q."""

    intercept: float = 0.0
    gap: float = 0.0
    speed: float = 0.0
    near: float = 0.0
    outward: float = 0.0
    heading: float = 0.0
    between: float = 0.0
    diverged: float = 0.0
    passed: float = 0.0
    fold: str = "belief"

    def __post_init__(self) -> None:
        """Reject an unknown ``fold``."""
        if self.fold not in ROUTE_FOLDS:
            raise ValueError(f"fold must be one of {ROUTE_FOLDS}, got {self.fold!r}")

    @classmethod
    def coefficient_names(cls) -> tuple[str, ...]:
        """The hazard's coefficients, in order (every field but ``fold``)."""
        return tuple(f.name for f in fields(cls) if f.name != "fold")

    def coefficients(self) -> FloatArray:
        """The coefficients as a vector (:meth:`coefficient_names` order)."""
        return np.array([float(getattr(self, k)) for k in self.coefficient_names()])


def hazard_design(exit_gap: ArrayLike, exit_cues: ArrayLike, v_interacting: ArrayLike) -> FloatArray:
    """(B, K, C) the hazard's inputs per candidate exit, C = len(:meth:`RouteParameters.coefficient_names`)."""
    g = np.atleast_2d(np.asarray(exit_gap, dtype=float))
    cues = np.atleast_2d(np.asarray(exit_cues, dtype=float)).reshape(g.shape[0], len(CUE_COLUMNS))
    v = np.nan_to_num(np.asarray(v_interacting, dtype=float).reshape(-1))
    valid = np.isfinite(g)
    gc = np.clip(np.where(valid, g, 0.0), *GAP_CLIP_M)
    near = np.zeros(g.shape, dtype=float)
    near[:, 0] = valid[:, 0]
    outward, heading, between = (np.nan_to_num(cues[:, j]) for j in range(3))
    defined = np.isfinite(cues[:, 2]).astype(float)
    ones = np.ones(g.shape)
    return np.stack([
        ones,
        gc / GAP_SCALE_M,
        ones * (v / SPEED_SCALE_MPS)[:, None],
        near,
        near * (outward / OUTWARD_SCALE_M)[:, None],
        near * (heading / HEADING_SCALE_RAD)[:, None],
        near * np.clip(between, *BETWEEN_CLIP)[:, None],
        near * defined[:, None],
        near * np.maximum(-gc, 0.0) / PASSED_SCALE_M,
    ], axis=-1)


def exit_log_hazards(design: FloatArray, coefficients: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(log h_k, log (1 - h_k)) per candidate exit, (B, K) each."""
    c = np.asarray(coefficients, dtype=float)
    # term by term, not ``design @ c``: the same numbers for a pair-frame whatever batch it is in (BLAS may not)
    z = design[..., 0] * c[0]
    for j in range(1, c.shape[0]):
        z = z + design[..., j] * c[j]
    return log_expit(z), log_expit(-z)


def log_expit(z: ArrayLike) -> FloatArray:
    """log(1 / (1 + exp(-z))), elementwise: scipy.special.log_expit's formula in numpy (the same bits: 14 million
    values, +-0, +-inf, NaN and the under/overflow edges, on the reference machine), without importing
    ``scipy.special`` into every ``predict`` process (~0.4 s)."""
    z = np.asarray(z, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        return np.where(z < 0, z - np.log1p(np.exp(z)), -np.log1p(np.exp(-z)))


def exit_probability(exit_gap: ArrayLike, exit_cues: ArrayLike, v_interacting: ArrayLike,
                     params: RouteParameters | None) -> FloatArray:
    """q = 1 - prod_k (1 - h_k): the probability that I leaves its path before the conflict point.

    ``exit_gap`` (B, K): the distances to the candidate exits (inf: none); ``exit_cues`` (B, 3): the nearest
    exit's :data:`CUE_COLUMNS`; ``params`` None: no route model (q = 0).
    """
    g = np.atleast_2d(np.asarray(exit_gap, dtype=float))
    if params is None or g.shape[1] == 0:
        return np.zeros(g.shape[0])
    _, log_stay = exit_log_hazards(hazard_design(g, exit_cues, v_interacting), params.coefficients())
    log_stay_all = np.sum(np.where(np.isfinite(g), log_stay, 0.0), axis=1)
    return -np.expm1(log_stay_all)


def fold_route(p_pass: ArrayLike, q: ArrayLike) -> FloatArray:
    """Pr(T reaches the conflict point first) = q + (1 - q) Pr(a_p): an I that leaves counts like one that yields."""
    q = np.asarray(q, dtype=float)
    return q + (1.0 - q) * np.asarray(p_pass, dtype=float)

"""The case study's trajectory features and the linear utility (paper section IV-C, eq. ``linear_cost``).

A target trajectory is a sequence of longitudinal positions ``s`` (Frenet, metres, signed relative to
the conflict point) sampled every ``dt`` seconds: the last :data:`HISTORY` observed positions
``s_{-2}, s_{-1}, s_0`` (``s_0`` is now) followed by the ``N`` future positions ``s_1 .. s_N``.
Speed, acceleration and jerk at step ``k = 1..N`` are backward differences (the paper: "linear
functions of the trajectories ... based on backward differentiation")::

    v_k    = (s_k - s_{k-1}) / dt
    acc_k  = (s_k - 2 s_{k-1} + s_{k-2}) / dt^2
    jerk_k = (s_k - 3 s_{k-1} + 3 s_{k-2} - s_{k-3}) / dt^3

so three history positions are exactly what step 1 needs.  The features (one per step, each in (0, 1])::

    speed       phi_1 = exp(-((v_k - v_traffic) / c_1)^2)
    acceleration phi_2 = exp(-(acc_k / c_2)^2)
    jerk        phi_3 = exp(-(jerk_k / c_3)^2)
    proximity   phi_4 = exp(-((s_I,k - s_k) / c_4)^2)

The paper prints the safety feature as exp(+(s_I - s_T)^2), which grows without bound; we use the
bounded proximity *penalty* above, which a negative weight theta_4 turns into a safety reward
(docs/model.md, point 2).  The scales ``c`` are ``UtilityModel.scales`` (the paper's features have
c = 1 and no v_traffic scale; scales make the weights comparable across units).  An absent
interacting vehicle (``s_I=None``) is infinitely far away: its proximity feature is 0.

The utility is u = theta^T sum_k phi_k (eq. ``linear_cost``).

Every function here is written once for two kinds of input: numpy arrays (time on the last axis,
any leading batch axes) and casadi column vectors (``SX``/``MX`` of length ``HISTORY + N``), so the
numeric values and the symbolic graphs that casadi differentiates (:mod:`cpt_predictor.utility.ioc`)
come from the same code.  The optimiser (:mod:`cpt_predictor.utility.solver`) derives its linear
maps from :func:`feature_arguments` too.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cpt_predictor.model.model_file import KNOWN_FEATURES, UtilityModel

#: Observed positions a trajectory starts with (``s_{-2}, s_{-1}, s_0``): enough for the jerk at step 1.
HISTORY = 3

Expr = Any  # a numpy array or a casadi SX/MX expression


def _is_symbolic(x: Any) -> bool:
    """A casadi expression (casadi is imported where one is built: not by the solver's numeric callers)."""
    ca = sys.modules.get("casadi")
    return ca is not None and isinstance(x, (ca.SX, ca.MX))


def _casadi() -> Any:
    import casadi

    return casadi


def _length(s: Expr) -> int:
    return int(s.shape[0]) if _is_symbolic(s) else int(np.shape(s)[-1])


def _window(s: Expr, start: int, stop: int) -> Expr:
    """Samples ``start .. stop-1`` along the time axis."""
    return s[start:stop] if _is_symbolic(s) else s[..., start:stop]


def _exp(x: Expr) -> Expr:
    return _casadi().exp(x) if _is_symbolic(x) else np.exp(x)


def _as_input(s: Expr) -> Expr:
    return s if _is_symbolic(s) else np.asarray(s, dtype=float)


def trajectory(s_hist: ArrayLike | Expr, s_future: ArrayLike | Expr) -> Expr:
    """History (``HISTORY`` positions ending now) followed by the future positions, along time."""
    h, f = _as_input(s_hist), _as_input(s_future)
    if _is_symbolic(h) or _is_symbolic(f):
        return _casadi().vertcat(h, f)
    h, f = np.asarray(h, dtype=float), np.asarray(f, dtype=float)
    lead = np.broadcast_shapes(h.shape[:-1], f.shape[:-1])
    h = np.broadcast_to(h, (*lead, h.shape[-1]))
    f = np.broadcast_to(f, (*lead, f.shape[-1]))
    return np.concatenate([h, f], axis=-1)


def kinematics(s: ArrayLike | Expr, dt: float) -> tuple[Expr, Expr, Expr]:
    """Speed, acceleration and jerk at steps 1..N by backward differences of positions ``s``.

    ``s`` holds ``HISTORY`` observed positions then N future ones (time on the last axis, or a casadi
    column); each result has N samples.
    """
    s = _as_input(s)
    n_all = _length(s)
    if n_all <= HISTORY:
        raise ValueError(f"a trajectory needs {HISTORY} history positions and at least 1 future one, got {n_all}")

    def lag(j: int) -> Expr:  # s_{k-j} for k = 1..N
        return _window(s, HISTORY - j, n_all - j)

    v = (lag(0) - lag(1)) / dt
    acc = (lag(0) - 2 * lag(1) + lag(2)) / dt**2
    jerk = (lag(0) - 3 * lag(1) + 3 * lag(2) - lag(3)) / dt**3
    return v, acc, jerk


def feature_arguments(
    s: ArrayLike | Expr, model: UtilityModel, s_I: ArrayLike | Expr | None = None
) -> list[Expr | None]:
    """Per feature of ``model.features``, the argument ``z`` of its Gaussian phi = exp(-(z / scale)^2).

    speed: v - v_traffic; acceleration: acc; jerk: jerk; proximity: s_I - s_T (``None`` when the
    interacting vehicle is absent).  ``s_I`` holds the interacting vehicle's positions at steps 1..N.
    """
    s = _as_input(s)
    v, acc, jerk = kinematics(s, model.dt)
    out: list[Expr | None] = []
    for name in model.features:
        if name == "speed":
            out.append(v - model.v_traffic)
        elif name == "acceleration":
            out.append(acc)
        elif name == "jerk":
            out.append(jerk)
        elif name == "proximity":
            out.append(None if s_I is None else _as_input(s_I) - _window(s, HISTORY, _length(s)))
        else:
            raise ValueError(f"unknown feature {name!r} (known: {', '.join(KNOWN_FEATURES)})")
    return out


def gaussian(z: Expr, scale: float) -> Expr:
    """exp(-(z / scale)^2): the shape of every feature."""
    return _exp(-((z / scale) ** 2))


def feature_values(s: ArrayLike | Expr, model: UtilityModel, s_I: ArrayLike | Expr | None = None) -> list[Expr]:
    """Per feature of ``model.features``, its value phi_k at steps 1..N (0 for an absent vehicle's proximity)."""
    out = []
    for z, scale in zip(feature_arguments(s, model, s_I), model.scales, strict=True):
        if z is None:
            n = _length(s) - HISTORY
            out.append(_casadi().DM.zeros(n, 1) if _is_symbolic(s) else np.zeros(np.shape(s)[:-1] + (n,)))
        else:
            out.append(gaussian(z, scale))
    return out


def feature_sums(s: ArrayLike | Expr, model: UtilityModel, s_I: ArrayLike | Expr | None = None) -> Expr:
    """sum_k phi_k over the horizon, one entry per feature: shape (..., M), or an (M, 1) casadi column."""
    phis = feature_values(s, model, s_I)
    if _is_symbolic(s) or (s_I is not None and _is_symbolic(s_I)):
        return _casadi().vertcat(*[_casadi().sum1(p) for p in phis])
    return np.stack([np.sum(p, axis=-1) for p in phis], axis=-1)


def linear_utility(theta: ArrayLike | Expr, sums: Expr) -> Expr:
    """u = theta^T sum_k phi_k, eq. ``linear_cost`` (``sums`` from :func:`feature_sums`)."""
    if _is_symbolic(theta) or _is_symbolic(sums):
        th = theta if _is_symbolic(theta) else _casadi().DM(np.asarray(theta, dtype=float).reshape(-1, 1))
        return _casadi().dot(_casadi().vec(th), sums)
    return np.asarray(sums, dtype=float) @ np.asarray(theta, dtype=float)


def utility(s: ArrayLike | Expr, model: UtilityModel, s_I: ArrayLike | Expr | None = None) -> Expr:
    """The utility of a trajectory ``s`` (history then future) under ``model.theta``, eq. ``linear_cost``."""
    return linear_utility(np.asarray(model.theta, dtype=float), feature_sums(s, model, s_I))

"""Figures of a CPT model: the weighting function (the paper's Fig. 4) and the value function (Fig. 1)."""

from __future__ import annotations

import os

import numpy as np

from cpt_predictor.model.decision import CptParameters
from cpt_predictor.model.prospect import value, weight


def _figure(width: float = 5.0, height: float = 4.0):  # matplotlib Figure, Agg backend
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=120)
    FigureCanvasAgg(fig)
    return fig


def plot_weighting(params: CptParameters, path: str | os.PathLike[str], title: str = "") -> None:
    """w+(p) (and w-(p) if delta differs) against the identity, eq. functional_form_w (paper Fig. 4)."""
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    p = np.linspace(0.0, 1.0, 401)
    ax.plot(p, p, "k--", lw=1, label="identity (expected utility)")
    ax.plot(p, weight(p, params.gamma), "r", lw=2, label=f"w+(p), gamma = {params.gamma:.4f}")
    if params.delta != params.gamma:
        ax.plot(p, weight(p, params.delta), "b", lw=1.5, label=f"w-(p), delta = {params.delta:.4f}")
    ax.set_xlabel("probability p (here: that the interacting vehicle yields)")
    ax.set_ylabel("decision weight w(p)")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or "Learned probability weighting")
    fig.tight_layout()
    fig.savefig(path)


def plot_value(params: CptParameters, path: str | os.PathLike[str], u_range: tuple[float, float] = (-20.0, 20.0),
               title: str = "") -> None:
    """v(u) against the identity, eq. functional_form_v (paper Fig. 1)."""
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    u = np.linspace(u_range[0], u_range[1], 401) + params.u0
    ax.plot(u, u - params.u0, "k--", lw=1, label="identity")
    ax.plot(u, value(u, params.u0, params.alpha, params.beta, params.lam), "r", lw=2,
            label=f"v(u): alpha={params.alpha:.4f}, beta={params.beta:.4f}, lambda={params.lam:.3f}")
    ax.axhline(0, color="grey", lw=0.5)
    ax.axvline(params.u0, color="grey", lw=0.5)
    ax.set_xlabel(f"utility u (reference u0 = {params.u0:.3g})")
    ax.set_ylabel("value v(u)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or "Learned value function")
    fig.tight_layout()
    fig.savefig(path)

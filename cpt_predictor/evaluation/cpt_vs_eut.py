"""Is the inverse-S weighting real on this data?  The interactive CPT model against its EUT special case.

The paper's claim is that CPT (alpha, gamma < 1) explains the decisions better than expected utility.  On the
same interactive utilities (:mod:`cpt_predictor.utility.outcomes`), :func:`cpt_vs_eut` fits

* EUT: the interaction weights, the belief, the ASC and the temperature (alpha = beta = gamma = delta =
  lambda = 1, u0 = 0);
* CPT: the same plus alpha, beta, gamma, delta and u0 (five more), started from the EUT optimum;

and reports the likelihood-ratio statistic 2 (LL_CPT - LL_EUT) with its chi-square p-value (5 degrees of
freedom), once counting every frame as independent (it is not: a pair's frames are 0.1 s apart, so this
overstates the evidence) and once scaled to one observation per target vehicle (the conservative count),
and a bootstrap by target of the five CPT parameters: targets are resampled with replacement and the CPT
stage refitted from the full-data optimum on every ``frame_stride``-th frame of the resample (the EUT part
stays at its full-data values, so the intervals are those of the CPT shape given the utilities and belief).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import chi2

from cpt_predictor.evaluation.pairs import pair_codes
from cpt_predictor.pair.cpt_fit import INTERACTIVE_CPT_FREE, INTERACTIVE_EUT_FREE, fit_interactive

#: The CPT parameters the EUT special case fixes.
CPT_EXTRA = tuple(k for k in INTERACTIVE_CPT_FREE if k not in INTERACTIVE_EUT_FREE)


@dataclass(frozen=True)
class CptVsEut:
    """The comparison's numbers (losses are mean log losses per frame, nats)."""

    n_frames: int
    n_targets: int
    eut_loss: float
    cpt_loss: float
    cpt_params: dict[str, float]
    lr_frames: float
    p_frames: float
    lr_targets: float
    p_targets: float
    bootstrap: dict[str, np.ndarray]  # parameter -> replicates

    def interval(self, name: str, level: float = 0.95) -> tuple[float, float]:
        """Percentile bootstrap interval of a parameter."""
        a = self.bootstrap[name]
        q = (1.0 - level) / 2.0
        return float(np.quantile(a, q)), float(np.quantile(a, 1.0 - q))

    def lines(self) -> list[str]:
        """Markdown lines of the comparison."""
        df = len(CPT_EXTRA)
        out = [
            "## CPT against EUT on the interactive utilities",
            "",
            f"{self.n_frames} frames of {self.n_targets} target vehicles; CPT frees {', '.join(CPT_EXTRA)} "
            f"({df} parameters) on top of the EUT model.",
            "",
            f"| | mean log loss | LR statistic | p (chi2, df {df}) |",
            "| --- | ---: | ---: | ---: |",
            f"| EUT | {self.eut_loss:.5f} | | |",
            f"| CPT, frames as independent | {self.cpt_loss:.5f} | {self.lr_frames:.1f} | {self.p_frames:.3g} |",
            f"| CPT, one observation per target | | {self.lr_targets:.2f} | {self.p_targets:.3g} |",
            "",
            "CPT parameters (all data): " + ", ".join(f"{k} = {v:.4g}" for k, v in self.cpt_params.items()),
            "",
        ]
        n = len(next(iter(self.bootstrap.values()))) if self.bootstrap else 0
        if n:
            out += [f"Bootstrap by target ({n} replicates), 95 % percentile intervals:", "",
                    "| | median | 95 % interval |", "| --- | ---: | --- |"]
            for k, a in self.bootstrap.items():
                lo, hi = self.interval(k)
                out.append(f"| {k} | {float(np.median(a)):.4g} | [{lo:.4g}, {hi:.4g}] |")
            out.append("")
        return out


def cpt_vs_eut(frames: Any, n_boot: int = 20, seed: int = 0, frame_stride: int = 5) -> CptVsEut:
    """Fit EUT and CPT on ``frames`` (interactive utilities of the shipped model) and compare them."""
    from cpt_predictor.evaluation.cpt_models import InteractiveModel

    model = InteractiveModel((INTERACTIVE_EUT_FREE,))
    inputs = model.inputs_for(frames)
    ok = np.flatnonzero(inputs.valid)
    inputs = inputs.subset(ok)
    y = np.asarray(frames.label_pass, dtype=bool)[ok]
    targets = pair_codes(frames, "target")[ok]
    eut = fit_interactive(inputs, y, stages=(INTERACTIVE_EUT_FREE,))
    cpt = fit_interactive(inputs, y, eut.params, eut.interaction, stages=(INTERACTIVE_CPT_FREE,), start_belief=False)
    n, n_t = len(y), int(np.unique(targets).size)
    gain = max(eut.loss - cpt.loss, 0.0)
    df = len(CPT_EXTRA)
    lr_f, lr_t = 2.0 * n * gain, 2.0 * n_t * gain
    rng = np.random.default_rng(seed)
    uniq = np.unique(targets)
    by_target = {t: np.flatnonzero(targets == t) for t in uniq}
    boot: dict[str, list[float]] = {k: [] for k in CPT_EXTRA}
    for _ in range(n_boot):
        pick = rng.choice(uniq, size=uniq.size, replace=True)
        idx = np.concatenate([by_target[t] for t in pick])[::max(1, frame_stride)]
        sub, ys = inputs.subset(idx), y[idx]
        fit = fit_interactive(sub, ys, cpt.params, cpt.interaction, stages=(INTERACTIVE_CPT_FREE,),
                              start_belief=False, max_iter=150)
        for k in CPT_EXTRA:
            boot[k].append(float(getattr(fit.params, k)))
    return CptVsEut(
        n_frames=n, n_targets=n_t, eut_loss=eut.loss, cpt_loss=cpt.loss,
        cpt_params={k: float(getattr(cpt.params, k)) for k in CPT_EXTRA},
        lr_frames=lr_f, p_frames=float(chi2.sf(lr_f, df)), lr_targets=lr_t, p_targets=float(chi2.sf(lr_t, df)),
        bootstrap={k: np.array(v) for k, v in boot.items()},
    )

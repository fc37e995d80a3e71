"""The evaluation report: Markdown tables (mean ± std over folds), PNG plots and the tidy CSV.

Files written into the output directory by :func:`write_report`:

* ``report.md`` — the Table 1 equivalent (success rate per model and protocol, next to the
  paper's numbers), one table of every metric per protocol, the data-efficiency table, the
  accuracy against time before the conflict point, and the plots;
* ``results.csv`` — one row per (protocol, model, fold) with every metric (:data:`ROW_COLUMNS`);
* ``reliability.png``, ``accuracy_vs_time.png`` — from the pooled out-of-fold predictions of
  experiment 1 (the honest protocol) or of the first protocol present;
* ``data_efficiency.png`` — success rate and log loss against the number of training pairs.

Plots use matplotlib's object API with the Agg canvas (no pyplot state, no display needed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cpt_predictor.evaluation.metrics import (
    DEFAULT_TIME_EDGES_S,
    METRIC_NAMES,
    accuracy_by_time,
    reliability_diagram,
)
from cpt_predictor.evaluation.protocols import CROSS, CURVE, EXP1, EXP2, EvaluationResults, mean_std

#: The paper's Table 1 (DR_USA_Roundabout_FT, 67 pairs), success rates in %, per model and protocol.
PAPER_TABLE1: dict[str, dict[str, str]] = {
    "ttc": {EXP1: "81.82", EXP2: "81.82"},
    "lstm": {EXP1: "65", EXP2: "97"},
    "cpt_rank": {EXP1: "95.45", EXP2: "95.45"},
    "cpt_eq12": {EXP1: "95.45", EXP2: "95.45"},
}

PROTOCOL_SHORT: dict[str, str] = {EXP1: "exp. 1, by pair", EXP2: "exp. 2, shuffled frames", CROSS: "cross-scenario"}

PROTOCOL_TITLES: dict[str, str] = {
    EXP1: "Experiment 1: k-fold split by pair",
    EXP2: "Experiment 2: shuffled frames",
    CROSS: "Cross-scenario",
    CURVE: "Data efficiency",
}

METRIC_TITLES: dict[str, str] = {
    "success_rate": "success rate (%)",
    "log_loss": "log loss (nats)",
    "brier": "Brier",
    "roc_auc": "ROC AUC",
    "ece": "ECE",
}


def format_mean_std(values: Sequence[float], percent: bool = False, digits: int = 3) -> str:
    """``"m ± s"`` over the non-NaN values (``"m"`` for one value, ``"n/a"`` for none); ``percent`` scales by 100."""
    m, s, n = mean_std(values)
    if n == 0:
        return "n/a"
    scale, d = (100.0, 1) if percent else (1.0, digits)
    return f"{m * scale:.{d}f}" if n == 1 else f"{m * scale:.{d}f} ± {s * scale:.{d}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def table1_lines(results: EvaluationResults) -> list[str]:
    """Success rate (mean ± std over folds) per model and protocol, with the paper's value in brackets."""
    protocols = [p for p in results.protocols() if p != CURVE]
    header = ["model", *[PROTOCOL_TITLES.get(p, p).split(":")[0] for p in protocols]]
    rows = []
    for model in results.models():
        cells = [model]
        for prot in protocols:
            sel = results.select(prot, model)
            cell = format_mean_std([r["success_rate"] for r in sel], percent=True) if sel else "—"
            paper = PAPER_TABLE1.get(model, {}).get(prot)
            cells.append(f"{cell} (paper {paper})" if paper and sel else cell)
        rows.append(cells)
    return _table(header, rows)


def protocol_lines(results: EvaluationResults, protocol: str) -> list[str]:
    """Every metric (mean ± std over folds) per model of one protocol."""
    header = ["model", "folds", "train pairs", "test frames", *[METRIC_TITLES[m] for m in METRIC_NAMES], "fit (s)"]
    rows = []
    for model in results.models(protocol):
        sel = results.select(protocol, model)
        rows.append(
            [
                model,
                str(len(sel)),
                format_mean_std([float(r["n_train_pairs"]) for r in sel], digits=0),
                format_mean_std([float(r["n_test"]) for r in sel], digits=0),
                *[format_mean_std([r[m] for r in sel], percent=(m == "success_rate")) for m in METRIC_NAMES],
                format_mean_std([r["fit_s"] for r in sel], digits=2),
            ]
        )
    return _table(header, rows)


def curve_points(results: EvaluationResults, model: str, metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n_train_pairs, mean, std) of one metric of the data-efficiency curve over repeats, sorted by size."""
    sel = results.select(CURVE, model)
    sizes = sorted({int(r["n_train_pairs"]) for r in sel})
    stats = [mean_std([r[metric] for r in sel if int(r["n_train_pairs"]) == n]) for n in sizes]
    return np.array(sizes), np.array([s[0] for s in stats]), np.array([s[1] for s in stats])


def curve_lines(results: EvaluationResults) -> list[str]:
    """Success rate and log loss per model against the number of training pairs."""
    sizes = sorted({int(r["n_train_pairs"]) for r in results.select(CURVE)})
    header = ["model", "metric", *[f"{n} pairs" for n in sizes]]
    rows = []
    for model in results.models(CURVE):
        sel = results.select(CURVE, model)
        for metric in ("success_rate", "log_loss"):
            cells = [model, METRIC_TITLES[metric]]
            for n in sizes:
                vals = [r[metric] for r in sel if int(r["n_train_pairs"]) == n]
                cells.append(format_mean_std(vals, percent=(metric == "success_rate")) if vals else "—")
            rows.append(cells)
    return _table(header, rows)


def time_lines(results: EvaluationResults, protocol: str, edges: Sequence[float] = DEFAULT_TIME_EDGES_S) -> list[str]:
    """Pooled success rate per bin of time before the conflict point, one row per model."""
    models = results.models(protocol)
    if not models:
        return []
    first = accuracy_by_time(*results.pooled(protocol, models[0]), edges=edges)
    header = ["model", *[f"{lab} (n={c})" for lab, c in zip(first.labels(), first.count, strict=True)]]
    rows = []
    for model in models:
        acc = accuracy_by_time(*results.pooled(protocol, model), edges=edges)
        rows.append([model, *["n/a" if math.isnan(a) else f"{100 * a:.1f}" for a in acc.accuracy]])
    return _table(header, rows)


def _figure(width: float = 6.0, height: float = 4.5):  # matplotlib Figure
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=100, layout="constrained")


def plot_reliability(results: EvaluationResults, protocol: str, path: Path, n_bins: int = 10) -> Path:
    """Reliability diagram (observed pass frequency against mean predicted Pr(a_p)) per model."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1], color="0.6", linestyle="--", label="perfectly calibrated")
    for model in results.models(protocol):
        y, p, _ = results.pooled(protocol, model)
        rd = reliability_diagram(y, p, n_bins)
        ok = rd.count > 0
        (line,) = ax.plot(rd.mean_predicted[ok], rd.observed_frequency[ok],
                          label=f"{model} (ECE {rd.expected_calibration_error:.3f})")
        ax.scatter(rd.mean_predicted[ok], rd.observed_frequency[ok], s=8 + 150 * rd.count[ok] / rd.count.max(),
                   color=line.get_color(), zorder=3)
    ax.set(xlim=(-0.02, 1.02), ylim=(-0.02, 1.02), xlabel="mean predicted Pr(pass) (marker area ~ frames in bin)",
           ylabel="observed pass frequency",
           title=f"Reliability diagram ({PROTOCOL_SHORT.get(protocol, protocol)}, pooled test folds)")
    ax.legend(loc="upper left", fontsize="small")
    fig.savefig(path)
    return path


def plot_accuracy_vs_time(
    results: EvaluationResults, protocol: str, path: Path, edges: Sequence[float] = DEFAULT_TIME_EDGES_S
) -> Path:
    """Success rate per bin of time before the conflict point, one line per model."""
    fig = _figure()
    ax = fig.add_subplot()
    labels: list[str] = []
    for model in results.models(protocol):
        acc = accuracy_by_time(*results.pooled(protocol, model), edges=edges)
        labels = acc.labels()
        ax.plot(np.arange(len(labels)), 100 * acc.accuracy, marker="o", label=model)
    ax.set_xticks(np.arange(len(labels)), labels, rotation=30)
    ax.set(xlabel="time until the first vehicle reaches the conflict point", ylabel="success rate (%)",
           ylim=(0, 100), title=f"Accuracy vs time before the CP ({PROTOCOL_SHORT.get(protocol, protocol)})")
    ax.legend(fontsize="small")
    fig.savefig(path)
    return path


def plot_data_efficiency(results: EvaluationResults, path: Path) -> Path:
    """Success rate and log loss (mean ± std over repeats) against the number of training pairs."""
    from matplotlib.ticker import NullFormatter, NullLocator

    fig = _figure(10.0, 4.0)
    axes = fig.subplots(1, 2)
    sizes = sorted({int(r["n_train_pairs"]) for r in results.select(CURVE)})
    for ax, metric, scale in zip(axes, ("success_rate", "log_loss"), (100.0, 1.0), strict=True):
        for model in results.models(CURVE):
            n, m, s = curve_points(results, model, metric)
            ax.errorbar(n, scale * m, yerr=scale * s, marker="o", capsize=3, label=model)
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks(sizes, [str(n) for n in sizes])
        ax.set(xlabel="training pairs", ylabel=METRIC_TITLES[metric] + " (mean ± std over repeats)")
        if metric == "success_rate":
            ax.set_ylim(top=100.5)
        else:
            ax.set_ylim(bottom=0.0)
        ax.legend(fontsize="small")
    fig.suptitle("Data efficiency (test on held-out pairs)")
    fig.savefig(path)
    return path


def write_report(
    results: EvaluationResults,
    out_dir: str | Path,
    title: str = "cpt_predictor evaluation",
    meta: Mapping[str, str] | None = None,
) -> Path:
    """Write ``report.md``, ``results.csv`` and the PNG plots into ``out_dir`` (created); returns the report path."""
    if not results.rows:
        raise ValueError("no evaluation results to report")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results.write_csv(out / "results.csv")
    protocols = results.protocols()
    plot_protocol = EXP1 if EXP1 in protocols else next((p for p in protocols if p != CURVE), None)

    lines = [f"# {title}", ""]
    for key, value in (meta or {}).items():
        lines.append(f"- **{key}**: {value}")
    lines += [
        "",
        "Mean ± sample standard deviation over folds (repeats); success rate = accuracy of "
        "Pr(pass) > 0.5; log loss in nats; ECE over 10 equal-width bins; ROC AUC n/a where a test "
        "fold has one class only.",
        "",
        "## Table 1 equivalent: success rate (%)",
        "",
        "The paper (DR_USA_Roundabout_FT, 67 pairs) reports one number per model; it is shown in brackets "
        "for the protocol it refers to (TTC and CPT: a single number, repeated).",
        "",
        *table1_lines(results),
        "",
    ]
    for prot in protocols:
        if prot == CURVE:
            continue
        details = sorted({str(r["detail"]) for r in results.select(prot)} - {""})
        lines += [f"## {PROTOCOL_TITLES.get(prot, prot)}", ""]
        if details:
            lines += [f"Split: {', '.join(details)}.", ""]
        lines += [*protocol_lines(results, prot), ""]
    if CURVE in protocols:
        plot_data_efficiency(results, out / "data_efficiency.png")
        lines += [f"## {PROTOCOL_TITLES[CURVE]}", "", *curve_lines(results), "",
                  "![data efficiency](data_efficiency.png)", ""]
    if plot_protocol is not None:
        plot_reliability(results, plot_protocol, out / "reliability.png")
        plot_accuracy_vs_time(results, plot_protocol, out / "accuracy_vs_time.png")
        name = PROTOCOL_TITLES.get(plot_protocol, plot_protocol)
        lines += [
            f"## Accuracy against time before the conflict point ({name}, pooled test folds), %",
            "",
            *time_lines(results, plot_protocol),
            "",
            "![accuracy vs time](accuracy_vs_time.png)",
            "",
            f"## Reliability diagram ({name}, pooled test folds)",
            "",
            "![reliability diagram](reliability.png)",
            "",
        ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path

"""The paper's hierarchical learning (section III-B), end to end from track files to a parameter file.

1. Interaction cases, frames and decision-free segments from the track files
   (:mod:`cpt_predictor.data`), one pure task per file.
2. theta by continuous inverse optimal control on the decision-free segments of merging
   drivers (:func:`cpt_predictor.utility.ioc.fit_theta`; Assumption 1: the utility does not
   depend on the decision).  The segments' positions are rebuilt from their speeds (the
   projected positions are too noisy for jerk).
3. The proximity (safety) weight is not identified by decision-free driving (there is nobody to
   be close to), yet it is what makes a failed pass worse than yielding.  It is chosen on a grid
   (:data:`PROXIMITY_GRID`) by the logistic loss of step 4 on a seeded subsample of the labelled
   frames: the same criterion as alpha and gamma, so it is part of the decision-level fit.
4. The three utilities of every labelled frame (Assumption 2) and p_Iy, then alpha and gamma (or
   the full CPT) by logistic regression (:func:`cpt_predictor.pair.cpt_fit.fit_cpt`).

Steps 1 and the utilities of step 3 are independent per file / per chunk of frames and run on a
pool of local processes (``workers``; default all cores).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field, replace
from datetime import date
from pathlib import Path
from typing import Any

import numpy as np

from cpt_predictor.data import CaseParams, FileExtraction, FrameSet, Segment, combine_extractions, extract_file
from cpt_predictor.data.passages import RouteSamples
from cpt_predictor.data.segments import stack_segments
from cpt_predictor.executors import SerialExecutor, make_executor
from cpt_predictor.model.model_file import ModelFile, Provenance, UtilityModel
from cpt_predictor.model.route import MAX_EXITS
from cpt_predictor.pair.cpt_fit import PAPER_FREE, CptFit, fit_cpt
from cpt_predictor.pair.pair_model import PairInputs, PairWindows, pair_inputs, predict_from_inputs
from cpt_predictor.scene.routes import PathExit, route_features

#: Frames per utility task (a task is one batched solver call).
CHUNK = 2000
#: At most this many decision-free segments go into the IOC fit (seeded subsample).
MAX_SEGMENTS = 400
#: Candidate proximity weights (a penalty: <= 0) and the frames used to choose one.
PROXIMITY_GRID = (0.0, -1.0, -3.0, -10.0, -30.0, -100.0)
PROXIMITY_FRAMES = 3000
#: Frames per utility task of the proximity grid search (so its tasks spread evenly over the workers).
PROXIMITY_CHUNK = 500

Progress = Callable[[str, int, int], None]


def _no_progress(step: str, done: int, total: int) -> None:
    return None


@dataclass
class TrainingData:
    """What the track files gave: cases, their frames, and decision-free segments."""

    files: list[str]
    n_rows: int
    cases: list[Any]
    frames: FrameSet
    segments: list[Segment]
    drop_counts: dict[str, int] = field(default_factory=dict)
    #: the route model's samples (:func:`cpt_predictor.data.passages.route_samples`), if extracted
    route_samples: RouteSamples | None = None


@dataclass
class TrainingResult:
    """The trained parameter file and how each step went."""

    model: ModelFile
    data: TrainingData
    ioc: Any
    fit: CptFit
    inputs: PairInputs
    seconds: dict[str, float]
    metrics: dict[str, float]
    proximity_losses: dict[float, float] = field(default_factory=dict)
    #: the parameters fitted (named in the provenance)
    free: tuple[str, ...] = ()


# -- workers (module level, so they pickle; the executors: cpt_predictor.executors) ------------

_SCENES: dict[str, Any] = {}


def _scene(map_path: str) -> Any:
    from cpt_predictor.scene.scene import Scene

    if map_path not in _SCENES:
        _SCENES[map_path] = Scene.from_map(map_path)
    return _SCENES[map_path]


def _extract_task(map_path: str, track_path: str, params: CaseParams, routes: bool = False) -> FileExtraction:
    return extract_file(_scene(map_path), track_path, params, segments=True, routes=routes)


def _inputs_task(windows: PairWindows, utility: UtilityModel) -> PairInputs:
    return pair_inputs(windows, utility)


def extract_training_data(
    map_path: str,
    track_paths: Sequence[str],
    params: CaseParams | None = None,
    executor: Executor | None = None,
    progress: Progress = _no_progress,
    routes: bool = False,
) -> TrainingData:
    """Cases, frames and decision-free segments of the track files (one task per file); with ``routes`` the
    route model's samples too."""
    params = params or CaseParams()
    ex = executor or SerialExecutor()
    futures = [ex.submit(_extract_task, str(map_path), str(p), params, routes) for p in track_paths]
    parts = []
    for i, f in enumerate(futures):
        parts.append(f.result())
        progress("extract", i + 1, len(futures))
    return training_data(parts)


def training_data(parts: Sequence[FileExtraction]) -> TrainingData:
    """The :class:`TrainingData` of per-file extractions (in their order)."""
    cases, frames = combine_extractions(parts)
    drops: dict[str, int] = {}
    for p in parts:
        for k, v in p.counts.items():
            drops[k] = drops.get(k, 0) + int(v)
    return TrainingData(
        files=[p.file for p in parts],
        n_rows=sum(p.n_rows for p in parts),
        cases=cases,
        frames=frames,
        segments=[s for p in parts for s in p.segments],
        drop_counts=drops,
        route_samples=(RouteSamples.concat([p.route_samples for p in parts if p.route_samples is not None])
                       if any(p.route_samples is not None for p in parts) else None),
    )


def fit_utility(
    segments: Sequence[Segment], utility: UtilityModel, max_segments: int = MAX_SEGMENTS, seed: int = 0
) -> tuple[UtilityModel, Any]:
    """theta by IOC on (a seeded subsample of) the merging drivers' decision-free segments."""
    from cpt_predictor.utility.ioc import fit_theta

    merging = [s for s in segments if s.role == "merging" and len(s.s) == utility.horizon + 3]
    if not merging:
        raise ValueError(f"no decision-free merging segments of {utility.horizon + 3} samples to learn theta from")
    rng = np.random.default_rng(seed)
    if len(merging) > max_segments:
        merging = [merging[i] for i in sorted(rng.choice(len(merging), max_segments, replace=False))]
    demos = list(stack_segments(merging, "s_from_speed"))
    result = fit_theta(demos, utility)
    return replace(utility, theta=tuple(float(t) for t in result.theta)), result


def frame_windows(frames: FrameSet, exits: Mapping[str, tuple[PathExit, ...]] | None = None) -> PairWindows:
    """The frames as the pair model's windows; ``exits`` (zone id -> its circulating path's exits): with I's
    route cues (:func:`cpt_predictor.scene.routes.route_features`), else none."""
    gap = cues = None
    if exits:
        gap = np.full((len(frames), MAX_EXITS), np.inf)
        cues = np.full((len(frames), 3), np.nan)
        for zone in np.unique(frames.zone_id):
            rows = np.flatnonzero(frames.zone_id == zone)
            f = route_features(exits.get(str(zone), ()), frames.s_I[rows], frames.d_I[rows], frames.v_I[rows])
            gap[rows] = f.gap
            cues[rows] = np.column_stack([f.outward, f.heading, f.between])
    return PairWindows(frames.s_T, frames.v_T, frames.s_I, frames.v_I, frames.stop_line_s, gap, cues)


def _submit_frame_inputs(frames: FrameSet, utility: UtilityModel, ex: Executor, chunk: int,
                         exits: Mapping[str, tuple[PathExit, ...]] | None = None) -> list[Future]:
    """One utility task per chunk of frames, submitted (not waited for)."""
    n = len(frames)
    if n == 0:
        raise ValueError("no labelled frames: nothing to fit the CPT parameters on")
    w = frame_windows(frames, exits)
    futures = []
    for a in range(0, n, chunk):
        futures.append(ex.submit(_inputs_task, w.subset(slice(a, min(n, a + chunk))), utility))
    return futures


def frame_inputs(
    frames: FrameSet,
    utility: UtilityModel,
    executor: Executor | None = None,
    chunk: int = CHUNK,
    progress: Progress = _no_progress,
    exits: Mapping[str, tuple[PathExit, ...]] | None = None,
) -> PairInputs:
    """The utilities, TTCs and p_Iy of every frame (one task per chunk of frames); ``exits``: I's route cues
    too (:func:`frame_windows`)."""
    futures = _submit_frame_inputs(frames, utility, executor or SerialExecutor(), chunk, exits)
    parts = []
    for i, f in enumerate(futures):
        parts.append(f.result())
        progress("utilities", i + 1, len(futures))
    return PairInputs.concat(parts)


def with_theta(utility: UtilityModel, feature: str, value: float) -> UtilityModel:
    """``utility`` with one feature's weight replaced."""
    theta = list(utility.theta)
    theta[list(utility.features).index(feature)] = float(value)
    return replace(utility, theta=tuple(theta))


def grid_search(
    frames: FrameSet,
    candidates: dict[float, UtilityModel],
    loss: Callable[[PairInputs, np.ndarray], float],
    n_frames: int = PROXIMITY_FRAMES,
    executor: Executor | None = None,
    seed: int = 0,
) -> tuple[float, dict[float, float]]:
    """The key of ``candidates`` whose utilities give the lowest ``loss(inputs, labels)`` on a seeded
    subsample of ``n_frames`` labelled frames, and every candidate's loss.

    Every candidate's utility tasks are submitted at once (all workers busy), then the fits run in order.
    """
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(frames), min(n_frames, len(frames)), replace=False))
    sub = frames.subset(idx)
    ex = executor or SerialExecutor()
    futures = {k: _submit_frame_inputs(sub, u, ex, PROXIMITY_CHUNK) for k, u in candidates.items()}
    losses = {k: loss(PairInputs.concat([f.result() for f in fs]), sub.label_pass) for k, fs in futures.items()}
    return min(losses, key=losses.__getitem__), losses


def fit_proximity_weight(
    frames: FrameSet,
    utility: UtilityModel,
    base: Any,
    free: tuple[str, ...],
    grid: Sequence[float] = PROXIMITY_GRID,
    n_frames: int = PROXIMITY_FRAMES,
    executor: Executor | None = None,
    seed: int = 0,
) -> tuple[UtilityModel, dict[float, float]]:
    """The proximity weight of ``grid`` with the lowest CPT log loss on a subsample of frames (step 3)."""
    if "proximity" not in utility.features or not grid:
        return utility, {}
    best, losses = grid_search(
        frames, {float(w): with_theta(utility, "proximity", w) for w in grid},
        lambda inputs, y: fit_cpt(inputs, y, base, free=free, starts=2).loss, n_frames, executor, seed)
    return with_theta(utility, "proximity", best), losses


def success_and_log_loss(inputs: PairInputs, label_pass: np.ndarray, model: ModelFile) -> dict[str, float]:
    """Training-set success rate and mean log loss of a model on precomputed inputs."""
    p = np.clip(predict_from_inputs(inputs, model.cpt, model.interaction, model.route).p_pass, 1e-15, 1 - 1e-15)
    y = np.asarray(label_pass, dtype=bool)
    return {
        "train_success_rate": float(np.mean((p > 0.5) == y)),
        "train_log_loss": float(-np.mean(np.where(y, np.log(p), np.log1p(-p)))),
    }


#: Candidate reaction (commitment) times of the interactive model's failed pass (s; Green 2000: 0.75-1.5 s).
REACTION_TIME_GRID = (0.75, 1.0, 1.5)


def interactive_utility(utility: UtilityModel) -> UtilityModel:
    """``utility`` for the interactive model: its outcome trajectories, and no proximity term (the zone
    sharing term of the failed pass replaces it)."""
    theta = tuple(0.0 if f == "proximity" else float(t) for f, t in zip(utility.features, utility.theta, strict=True))
    return replace(utility, outcomes="interactive", theta=theta)


def fit_reaction_time(
    frames: FrameSet,
    utility: UtilityModel,
    grid: Sequence[float] = REACTION_TIME_GRID,
    n_frames: int = PROXIMITY_FRAMES,
    executor: Executor | None = None,
    seed: int = 0,
) -> tuple[UtilityModel, dict[float, float]]:
    """The reaction time of ``grid`` whose interactive model (expected-utility stage) has the lowest log loss
    on a seeded subsample of the labelled frames (as the proximity weight of the paper's model)."""
    from cpt_predictor.pair.cpt_fit import INTERACTIVE_EUT_FREE, fit_interactive

    if not grid:
        return utility, {}

    def loss(inputs: PairInputs, y: np.ndarray) -> float:
        ok = np.flatnonzero(inputs.valid)
        return fit_interactive(inputs.subset(ok), y[ok], stages=(INTERACTIVE_EUT_FREE,)).loss

    best, losses = grid_search(frames, {float(t): replace(utility, reaction_time_s=float(t)) for t in grid}, loss,
                               n_frames, executor, seed)
    return replace(utility, reaction_time_s=best), losses


@dataclass(frozen=True)
class Mechanisms:
    """Which of the interactive model's issue-17 mechanisms a fit uses (chosen by ablation, docs/evaluation.md).

    * ``accel_belief``: the belief sees I's acceleration (``belief_a_interacting`` fitted);
    * ``inertia``: the state dependence of T's choice on its own acceleration (``inertia`` fitted);
    * ``target_zone``: where T's part of the conflict zone starts (``line`` or ``conflict``);
    * ``noise_stakes``: state-dependent noise (``noise_stakes`` fitted);
    * ``lapse``: a trembling-hand rate (``lapse`` fitted);
    * ``route``: the interacting vehicle's route model (:mod:`cpt_predictor.model.route`), fitted on the
      recorded circulating vehicles; ``route_fold``: how its exit probability enters the prediction
      (:class:`cpt_predictor.model.route.RouteParameters`).

    The TTC yield constant (``interaction.yield_ttc``, issue 19) is none of them: a fit starts and ends without it,
    and it is fitted afterwards on the recipe's cross-validated predictions (``scripts/fit_ttc_yield.py``), as the
    lapse of the junction file was chosen (docs/model.md section 9).
    """

    accel_belief: bool = True
    inertia: bool = True
    target_zone: str = "line"
    noise_stakes: bool = False
    lapse: bool = False
    route: bool = True
    route_fold: str = "belief"

    def extra_free(self) -> tuple[str, ...]:
        """The decision-level parameters these mechanisms add to the fit."""
        names = {"accel_belief": "belief_a_interacting", "inertia": "inertia", "noise_stakes": "noise_stakes",
                 "lapse": "lapse"}
        return tuple(p for flag, p in names.items() if getattr(self, flag))


#: The mechanisms of the shipped model.
SHIPPED_MECHANISMS = Mechanisms()


def fit_decision(inputs: PairInputs, label_pass: np.ndarray, base: Any, mechanisms: Mechanisms,
                 exit_probability: np.ndarray | None = None) -> Any:
    """The interactive model's decision-level fit: the expected-utility stage, then (from its optimum) the same
    with the ``mechanisms``' extra parameters, then the CPT stage with them
    (:func:`cpt_predictor.pair.cpt_fit.fit_interactive`).  Adding a mechanism by continuation from the base
    optimum keeps the fit in the base's basin: on FT the objective has flat valleys whose optima fit the
    training frames equally well and the held-out files very differently (docs/evaluation.md)."""
    from cpt_predictor.model.decision import InteractionParameters
    from cpt_predictor.pair.cpt_fit import INTERACTIVE_CPT_FREE, INTERACTIVE_EUT_FREE, fit_interactive

    extra = mechanisms.extra_free()
    stages: tuple[tuple[str, ...], ...] = (INTERACTIVE_EUT_FREE,)
    if extra:
        stages += ((*INTERACTIVE_EUT_FREE, *extra),)
    stages += ((*INTERACTIVE_CPT_FREE, *extra),)
    cpt = replace(base, asc_yield=0.0, lapse=1e-3 if mechanisms.lapse else 0.0)
    inter = InteractionParameters(target_zone=mechanisms.target_zone,
                                  noise_stakes=1e-3 if mechanisms.noise_stakes else 0.0)
    return fit_interactive(inputs, label_pass, cpt, inter, stages=stages, exit_probability=exit_probability,
                           exit_in_belief=mechanisms.route and mechanisms.route_fold == "belief")


def frames_within(frames: FrameSet, max_lead_s: float) -> FrameSet:
    """The frames at most ``max_lead_s`` seconds before the first of the two reaches the conflict point.

    Far from it (a target standing at its stop line, the priority car in a queue) who goes first is decided
    by traffic the pair does not show; fitted on those frames the decision level is pulled toward them and
    away from the frames it can predict (docs/model.md section 9)."""
    if not math.isfinite(max_lead_s):
        return frames
    return frames.subset(np.flatnonzero(frames.time_to_arrival_s <= max_lead_s))


def fit_model(
    data: TrainingData,
    base: ModelFile,
    free: tuple[str, ...] = PAPER_FREE,
    kind: str = "paper",
    learn_theta: bool = True,
    proximity_grid: Sequence[float] = PROXIMITY_GRID,
    executor: Executor | None = None,
    progress: Progress = _no_progress,
    exits: Mapping[str, tuple[PathExit, ...]] | None = None,
    mechanisms: Mechanisms = SHIPPED_MECHANISMS,
) -> TrainingResult:
    """theta (IOC) -> the reaction time or proximity grid -> utilities -> the decision level (and the route
    model) on extracted data: the part of :func:`train` after the extraction (the nested cross-validation runs
    it per fold).  ``exits``: zone id -> the circulating path's exits (the route model's and the frames'
    route cues)."""
    from cpt_predictor.data.passages import route_model_data
    from cpt_predictor.pair.route_fit import fit_route

    if kind not in ("paper", "interactive"):
        raise ValueError(f"kind = {kind!r}: a model is 'paper' or 'interactive'")
    interactive = kind == "interactive"
    ex = executor or SerialExecutor()
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    utility, ioc = (fit_utility(data.segments, base.utility) if learn_theta else (base.utility, None))
    seconds["ioc"] = time.perf_counter() - t0
    t = time.perf_counter()
    if interactive:
        utility, proximity_losses = fit_reaction_time(data.frames, interactive_utility(utility), executor=ex)
        seconds["reaction_time"] = time.perf_counter() - t
    else:
        utility = replace(utility, outcomes="paper")
        utility, proximity_losses = fit_proximity_weight(data.frames, utility, base.cpt, free, proximity_grid,
                                                         executor=ex)
        seconds["proximity"] = time.perf_counter() - t
    progress("proximity", 1, 1)
    t = time.perf_counter()
    use_route = interactive and mechanisms.route and data.route_samples is not None and len(data.route_samples) > 0
    inputs = frame_inputs(data.frames, utility, ex, progress=progress, exits=exits if use_route else None)
    seconds["utilities"] = time.perf_counter() - t
    t = time.perf_counter()
    frames = data.frames
    ok = inputs.valid
    if not ok.all():  # frames whose utilities failed are left out of the fit (and of the metrics)
        inputs = inputs.subset(np.flatnonzero(ok))
        frames = frames.subset(np.flatnonzero(ok))
    interaction = route = None
    if interactive:
        if use_route:
            assert data.route_samples is not None
            route = fit_route(route_model_data(data.route_samples, exits or {}), fold=mechanisms.route_fold)
            seconds["route"] = time.perf_counter() - t
        ifit = fit_decision(inputs, frames.label_pass, base.cpt, mechanisms,
                            inputs.exit_probability(route) if route is not None else None)
        fit = CptFit(ifit.params, ifit.loss, ifit.n_frames, ifit.converged, ifit.message)
        interaction = ifit.interaction
        from cpt_predictor.pair.cpt_fit import INTERACTIVE_CPT_FREE

        free = (*INTERACTIVE_CPT_FREE, *mechanisms.extra_free())
    else:
        fit = fit_cpt(inputs, frames.label_pass, base.cpt, free=free)
    seconds["cpt_fit"] = time.perf_counter() - t
    seconds["fit_total"] = time.perf_counter() - t0
    labels = frames.label_pass
    model = ModelFile(cpt=fit.params, utility=utility, provenance=Provenance(), interaction=interaction, route=route)
    # the training frames' I reached the conflict point: an outcome fold of the route is left out of their metrics
    scored = replace(model, route=None) if route is not None and route.fold == "outcome" else model
    metrics = {
        "cases": float(len(data.cases)),
        "frames": float(len(frames)),
        "frames_pass_fraction": float(np.mean(labels)) if len(labels) else 0.0,
        "segments_used": float(getattr(ioc, "n_demos", 0)),
        **success_and_log_loss(inputs, labels, scored),
    }
    if route is not None and data.route_samples is not None:
        metrics["route_samples"] = float(len(data.route_samples))
    return TrainingResult(model=model, data=replace(data, frames=frames), ioc=ioc, fit=fit, inputs=inputs,
                          seconds=seconds, metrics=metrics, proximity_losses=proximity_losses, free=free)


def train(
    map_path: str,
    track_paths: Sequence[str],
    base: ModelFile,
    free: tuple[str, ...] = PAPER_FREE,
    kind: str = "paper",
    learn_theta: bool = True,
    proximity_grid: Sequence[float] = PROXIMITY_GRID,
    workers: int | None = None,
    scheduler: str | None = None,
    command: str = "",
    progress: Progress = _no_progress,
    params: CaseParams | None = None,
    mechanisms: Mechanisms = SHIPPED_MECHANISMS,
    max_lead_s: float = math.inf,
) -> TrainingResult:
    """The whole hierarchy: data -> theta (IOC) -> utilities -> CPT parameters -> a parameter file.

    ``kind`` ``paper``: the paper's model, ``free`` its fitted CPT parameters, the proximity weight by grid.
    ``interactive``: the interactive model; ``free`` is ignored: the reaction time by grid
    (:func:`fit_reaction_time`), then the interaction weights, the belief, the ASC, the temperature and
    alpha, gamma, delta and the ``mechanisms``' parameters (:func:`fit_decision`), and the route model on the
    recorded circulating vehicles (:func:`cpt_predictor.pair.route_fit.fit_route`).

    ``max_lead_s``: the decision level is fitted on the frames at most this many seconds before the first
    arrival only (:func:`frames_within`; theta's segments are not frames and stay whole).
    """
    interactive = kind == "interactive"
    if kind not in ("paper", "interactive"):
        raise ValueError(f"kind = {kind!r}: a model is 'paper' or 'interactive'")
    t0 = time.perf_counter()
    executor = make_executor(workers, scheduler)
    try:
        data = extract_training_data(map_path, track_paths, params, executor, progress,
                                     routes=interactive and mechanisms.route)
        t_extract = time.perf_counter() - t0
        data = replace(data, frames=frames_within(data.frames, max_lead_s))
        exits = {str(z.id): z.circulating_exits for z in _scene(str(map_path)).zones}
        result = fit_model(data, base, free, kind, learn_theta, proximity_grid, executor, progress, exits,
                           mechanisms)
    finally:
        executor.shutdown() if hasattr(executor, "shutdown") else None
    data, metrics, free = result.data, result.metrics, result.free
    seconds = {"extract": t_extract, **result.seconds, "total": time.perf_counter() - t0}
    metrics["train_seconds"] = seconds["total"]
    names = sorted({Path(p).parent.name for p in track_paths})
    provenance = Provenance(
        data=f"{len(track_paths)} track files of {', '.join(names)} ({data.n_rows} rows; map {Path(map_path).name}); "
             f"{len(data.cases)} interaction cases, {len(data.frames)} frames"
             + (f" (those at most {max_lead_s:g} s before the first arrival)" if math.isfinite(max_lead_s) else "")
             + "; theta by IOC on "
             f"{metrics['segments_used']:.0f} decision-free merging segments; "
             + ("reaction time by grid search on the logistic loss; " if interactive else
                "proximity weight by grid search on the logistic loss; ")
             + f"fitted: {', '.join(free) or 'nothing'}"
             + (f"; route model on {metrics['route_samples']:.0f} samples of vehicles on the circulating paths"
                if "route_samples" in metrics else ""),
        date=date.today().isoformat(),
        command=command,
        metrics=metrics,
    )
    model = replace(result.model, provenance=provenance)
    return replace(result, model=model, seconds=seconds, metrics=metrics)

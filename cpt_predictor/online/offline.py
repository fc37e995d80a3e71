"""Offline prediction over recorded track files: the predictor core fed from a CSV.

``cpt-predictor predict`` and the node share :class:`~cpt_predictor.online.predictor.Predictor` and the
warm-started utilities of :mod:`~cpt_predictor.online.warm_starts`; this module only replays a track file frame by
frame (every distinct timestamp is a frame, all objects seen at it are its states) and writes the
rows.  Path assignment is precomputed per track with the time-series trackers
(:func:`~cpt_predictor.online.scene_predictor.track_assignments`), which give the same results as the
node's online trackers; the utilities are computed per run of a pair (its consecutive frames, each
warm-started from the one before, :mod:`~cpt_predictor.online.warm_starts`), in tasks of
:data:`BATCH` pair-frames handed to a pool of processes (by default one per worker at the end), which gives the same
numbers as the node's frame by frame: the solver treats every problem on its own, and a pair's warm
start is its own previous frame (see the tests).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections import Counter
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.formats.modes import ModeOutput
from cpt_predictor.formats.prediction_document import EGO_FIELDS, FLOAT_FIELDS
from cpt_predictor.formats.prediction_rows import PairKey, RowOptions, prediction_rows
from cpt_predictor.model.model_file import ModelFile, UtilityModel
from cpt_predictor.online.predictor import FrameColumns, FrameResult, ObjectState, Predictor, PredictorConfig
from cpt_predictor.online.scene_predictor import predictor_for_zones, track_assignments
from cpt_predictor.online.warm_starts import NO_ENTRY_MS, PairId, SolverStats, pair_id, shifted_warm_start
from cpt_predictor.pair.pair_model import (
    PairInputs,
    PairPrediction,
    PairWindows,
    pair_inputs_warm,
    predict_from_inputs,
    value_fields,
    warm_up_prediction,
)
from cpt_predictor.scene.conflicts import ConflictZone
from cpt_predictor.scene.reference_path import ReferencePath

#: The columns of ``cpt-predictor predict`` (the evaluation issue's CSV contract): the keys, then the
#: prediction's values (:data:`~cpt_predictor.formats.prediction_document.FLOAT_FIELDS`, as in the node's document).
CSV_COLUMNS = ("file", "timestamp_ms", "target_id", "interacting_id", *FLOAT_FIELDS)
#: The columns ``predict --ego-id`` adds (after the contract's).
EGO_COLUMNS = EGO_FIELDS
#: Pair-frames per utility task (whole runs of pairs, :func:`predict_tracks`) handed to an executor while
#: the replay goes on.  A task calls the solver once per step of its longest run, so small tasks multiply
#: the calls (each with its fixed cost): by default no task leaves before the end of the file, which is
#: then split into one task per worker (:func:`tail_tasks`).  ``predict --workers 2``, load ~4.5:
#: DR_USA_Intersection_GL 000 19.3 s with tasks of 4096 pair-frames, 13.3 s with 16384, 12.5 s at the end
#: only; DR_USA_Roundabout_FT 000 4.9-6.6 s, 4.9 s, 4.2-4.3 s (issue 20).
BATCH = 1 << 40
#: The columns of ``predict --trajectories``: per pair-frame, its two modes (``decision`` ``pass`` then
#: ``yield``, with the model's probability of that decision), one row per step k = 1..n at ``t_s`` = k step
#: after ``timestamp_ms`` (:class:`~cpt_predictor.formats.modes.ModeOutput`); ``s`` is T's arc length along
#: its path (m, relative to the conflict point), ``x``, ``y`` its position on the map, as the node publishes.
TRAJECTORY_COLUMNS = ("file", "timestamp_ms", "target_id", "interacting_id", "decision", "probability", "k", "t_s",
                      "s", "x", "y")


@dataclass
class PredictionTable:
    """The predictions of one track file: one key and one prediction per active pair and frame."""

    file: str
    keys: list[PairKey]
    prediction: PairPrediction | None
    frames: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    #: the rows' history windows (the modes are forecast from them; None: not kept)
    windows: PairWindows | None = None

    def __len__(self) -> int:
        """Number of rows."""
        return len(self.keys)

    def rows(self, options: RowOptions | None = None) -> list[dict[str, object]]:
        """Per pair: ``file``, then the row the node publishes (:func:`~.prediction_rows.prediction_rows`).

        Values are Python numbers; the CSV holds the :data:`CSV_COLUMNS` of each row (and, with an ego,
        its :data:`EGO_COLUMNS`).  ``options``: the ego (``predict --ego-id``); no modes (the CSV of
        ``--trajectories`` writes them at full precision, :func:`write_trajectories_csv`).
        """
        return [{"file": self.file, **row} for row in prediction_rows(self.keys, self.prediction, options)]


def track_file_name(path: str | os.PathLike[str]) -> str:
    """The ``file`` column: the track file's base name without ``.csv``."""
    name = Path(path).name
    return name[:-4] if name.endswith(".csv") else name


def frames_of_tracks(tracks: TrackTable) -> Iterator[tuple[int, np.ndarray]]:
    """(timestamp_ms, row indices) per distinct timestamp, in time order."""
    order = np.argsort(tracks.timestamp_ms, kind="stable")
    t = tracks.timestamp_ms[order]
    starts = np.flatnonzero(np.r_[True, np.diff(t) != 0])
    ends = np.r_[starts[1:], len(t)]
    for a, b in zip(starts, ends, strict=True):
        yield int(t[a]), order[a:b]


def replayed_frames(
    predictor: Predictor, zones: Sequence[ConflictZone], tracks: TrackTable, deferred: bool = False
) -> Iterator[tuple[int, list[PairKey], PairWindows | FrameColumns | None]]:
    """Feed a track table frame by frame through ``predictor`` (the core for ``zones``), as the node does.

    Yields per frame (timestamp_ms, its pair keys, their windows or None); ``predictor.rejected`` counts
    what the core refused.  ``deferred``: the frames' :class:`~cpt_predictor.online.predictor.FrameColumns`
    instead of windows (``predictor.windows_of`` makes many frames' windows in one call).
    """
    predictor.deferred_windows = deferred
    assign = track_assignments(zones, tracks)
    # per row as Python objects once (the same values as converting row by row)
    speed = np.hypot(tracks.vx, tracks.vy).tolist()
    ids = tracks.track_id.astype(str).tolist()
    xs, ys, psi = (np.asarray(a, dtype=float).tolist() for a in (tracks.x, tracks.y, tracks.psi_rad))
    for t_ms, rows in frames_of_tracks(tracks):
        rows_l = rows.tolist()
        states = [ObjectState(ids[r], t_ms, xs[r], ys[r], psi[r], speed[r]) for r in rows_l]
        res: FrameResult = predictor.step(t_ms, states, [assign[r] for r in rows_l])
        yield t_ms, list(res.keys) if res.windows is not None else [], res.windows


def predict_tracks(
    zones: Sequence[ConflictZone],
    model: ModelFile,
    tracks: TrackTable,
    file: str,
    config: PredictorConfig | None = None,
    executor: Executor | None = None,
    batch: int = BATCH,
    stats: SolverStats | None = None,
    threads: int = 1,
) -> PredictionTable:
    """Predictions for every active pair and frame of one track table, the numbers the node publishes.

    The replay runs in this process.  A pair's frames depend on each other through the warm start
    (:mod:`cpt_predictor.online.warm_starts`: each frame's problems start from the pair's previous
    frame), so the utilities are computed per *run* of a pair (its consecutive frames): runs are grouped
    into tasks of about ``batch`` pair-frames as they end and handed to ``executor`` (without one: one
    task, here, at the end), each task solving its runs step by step (the first frames of all its runs,
    then the second, ...; :func:`_runs_inputs`).  Every problem is solved on its own and a pair's warm
    start depends only on its own previous frame, so the numbers do not depend on the grouping, nor on
    the executor, and equal the node's frame-by-frame ones (``test_offline_batches``, the node
    equivalence tests).  Pairs whose utilities could not be computed are dropped and counted
    (``rejected["utility_failed"]``), as in the node.  ``stats``: the solver's counts are added to it.
    ``threads``: without an executor, the solver's batches are split over this many threads
    (:func:`~cpt_predictor.utility.solver.kernel_threads`; the same numbers).
    """
    if batch < 1:
        raise ValueError(f"batch = {batch!r} must be >= 1")
    keys: list[PairKey] = []
    frame_columns: list[FrameColumns | None] = []
    chunks: list[PairWindows] = []  # the windows of the frames made so far, in order (many frames each)
    frame_start: list[int] = []  # per frame: the index of its first pair-frame in ``keys``
    times: list[int] = []
    open_runs: dict[PairId, list[tuple[int, int]]] = {}
    pending: list[list[tuple[int, int]]] = []
    results: list[tuple[np.ndarray, Future[tuple[PairInputs, SolverStats]] | tuple[PairInputs, SolverStats]]] = []
    pending_size = n_frames = 0
    predictor = predictor_for_zones(zones, config)
    limit = batch if executor is not None else None  # in this process: one task, the fewest solver calls
    # the workers load the compiled kernels while the replay runs here, not after it (~0.6 s each)
    warming = ([executor.submit(warm_up_prediction, model) for _ in range(tail_tasks(executor))]
               if executor is not None else [])

    first_unmade = 0  # the first frame whose pairs are not in ``chunks`` yet

    def windows_so_far() -> PairWindows | None:
        """The windows of every pair-frame so far (row: its place in ``keys``), the new frames' made in one call."""
        nonlocal first_unmade
        new = [c for c in frame_columns[first_unmade:] if c is not None]
        first_unmade = len(frame_columns)
        if new:
            chunks.append(predictor.windows_of(new))
        if len(chunks) > 1:
            chunks[:] = [PairWindows.concat(chunks)]
        return chunks[0] if chunks else None

    def submit(parts: int = 1) -> None:
        nonlocal pending, pending_size
        windows = windows_so_far() if pending else None
        for runs in _balanced(pending, parts):
            assert windows is not None
            task, order = _runs_task(runs, windows, frame_start, times, keys)
            if executor is None:
                from cpt_predictor.utility.solver import kernel_threads

                with kernel_threads(threads):
                    results.append((order, _runs_inputs(task, model.utility)))
            else:
                results.append((order, executor.submit(_runs_inputs, task, model.utility)))
        pending, pending_size = [], 0

    def close(run: list[tuple[int, int]]) -> None:
        nonlocal pending_size
        pending.append(run)
        pending_size += len(run)

    for f, (t_ms, frame_keys, windows) in enumerate(replayed_frames(predictor, zones, tracks, deferred=True)):
        n_frames += 1
        times.append(t_ms)
        frame_start.append(len(keys))
        assert windows is None or isinstance(windows, FrameColumns)
        frame_columns.append(windows)
        present = set()
        for i, key in enumerate(frame_keys if windows is not None else []):
            pid = pair_id(key)
            present.add(pid)
            run = open_runs.get(pid)
            if run is not None and run[-1][0] == f - 1:
                run.append((f, i))
            else:
                if run is not None:
                    close(run)
                open_runs[pid] = [(f, i)]
        if windows is not None:
            keys.extend(frame_keys)
        for pid in [p for p in open_runs if p not in present]:
            close(open_runs.pop(pid))
        if limit is not None and pending_size >= limit:
            submit()
    for run in open_runs.values():
        close(run)
    submit(tail_tasks(executor) if executor is not None else 1)  # the last runs on every worker, not one
    rejected = Counter(predictor.rejected)
    prediction = None
    all_windows = windows_so_far()
    for w in warming:
        w.result()
    if results:
        done = [(order, r.result() if isinstance(r, Future) else r) for order, r in results]
        for _, (_, task_stats) in done:
            if stats is not None:
                stats.merge(task_stats)
        order = np.concatenate([o for o, _ in done])
        inputs = PairInputs.concat([inp for _, (inp, _) in done]).subset(np.argsort(order, kind="stable"))
        prediction = predict_from_inputs(inputs, model.cpt, model.interaction, model.route)
        ok = np.isfinite(prediction.p_pass)
        if not ok.all():
            rejected["utility_failed"] += int((~ok).sum())
            keep = np.flatnonzero(ok)
            keys = [keys[i] for i in keep]
            prediction = prediction.subset(keep)
            all_windows = all_windows.subset(keep) if all_windows is not None else None
    return PredictionTable(file=file, keys=keys, prediction=prediction, frames=n_frames, rejected=rejected,
                           windows=all_windows)


@dataclass
class _RunsTask:
    """The pair-frames of some runs of pairs, step by step: the runs' first frames, then their second, ..."""

    windows: PairWindows
    keys: list[PairKey]
    previous_t_ms: np.ndarray  # per pair-frame: the stream's previous frame (-1: the first of its run)
    steps: list[int]  # pair-frames per step
    runs: list[int]  # per pair-frame: its run (the warm-start slot: a pair's two runs never share one)


def tail_tasks(executor: Executor) -> int:
    """Tasks for the runs open at the end of a file: one per worker of ``executor`` (its ``_max_workers``, a
    local pool's), else one per core."""
    return max(1, int(getattr(executor, "_max_workers", 0) or os.cpu_count() or 1))


def _balanced(runs: list[list[tuple[int, int]]], parts: int) -> list[list[list[tuple[int, int]]]]:
    """``runs`` in at most ``parts`` groups of about equal pair-frames (longest first to the lightest group)."""
    if len(runs) <= 1 or parts <= 1:
        return [runs] if runs else []
    groups: list[list[list[tuple[int, int]]]] = [[] for _ in range(min(parts, len(runs)))]
    sizes = [0] * len(groups)
    for run in sorted(runs, key=len, reverse=True):
        g = sizes.index(min(sizes))
        groups[g].append(run)
        sizes[g] += len(run)
    return groups


def _runs_task(runs: list[list[tuple[int, int]]], windows: PairWindows, frame_start: Sequence[int],
               times: Sequence[int], keys: Sequence[PairKey]) -> tuple[_RunsTask, np.ndarray]:
    """The task of ``runs`` (each a list of (frame, row)), and each of its pair-frames' index in ``keys``
    (``windows``: those of ``keys``, at least up to the runs' last frame)."""
    lengths = np.array([len(r) for r in runs], dtype=np.int64)
    cells = np.array([cell for run in runs for cell in run], dtype=np.int64).reshape(-1, 2)  # (frame, row)
    run_of = np.repeat(np.arange(len(runs)), lengths)
    k_of = np.arange(len(cells)) - np.repeat(np.cumsum(lengths) - lengths, lengths)  # the step within its run
    by_step = np.lexsort((run_of, k_of))  # step by step, runs in order within a step
    frame, row, k, run = cells[by_step, 0], cells[by_step, 1], k_of[by_step], run_of[by_step]
    steps = np.bincount(k, minlength=int(lengths.max())).tolist()
    order = np.asarray(frame_start, dtype=np.int64)[frame] + row
    previous = np.where(k > 0, np.asarray(times, dtype=np.int64)[np.maximum(frame - 1, 0)], -1)
    return _RunsTask(windows.subset(order), [keys[g] for g in order.tolist()], previous, steps, run.tolist()), order


def _runs_inputs(task: _RunsTask, utility: UtilityModel) -> tuple[PairInputs, SolverStats]:
    """One task: its pair-frames' inputs (in task order), each run warm-started from its previous frame.

    Step by step, each step's warm starts taken from the step before by run (a run's frames are its rows of
    consecutive steps, the runs in order in each) by the node's rule (:func:`shifted_warm_start`), each run its
    own slot: two runs of one pair solved side by side keep apart.
    """
    stats = SolverStats()
    runs = np.asarray(task.runs, dtype=np.int64)
    t = np.array([k.t_ms for k in task.keys], dtype=np.int64)
    parts, a = [], 0
    solutions, runs_b, t_b = None, runs[:0], t[:0]  # the previous step's solutions, runs (ascending) and stamps
    for size in task.steps:
        sl = slice(a, a + size)
        at = np.minimum(np.searchsorted(runs_b, runs[sl]), max(len(runs_b) - 1, 0))
        entry_t = (np.where(runs_b[at] == runs[sl], t_b[at], NO_ENTRY_MS) if len(runs_b)
                   else np.full(size, NO_ENTRY_MS, dtype=np.int64))
        warm = shifted_warm_start(t[sl], entry_t, task.previous_t_ms[sl], solutions, at, utility)
        inputs, solutions = pair_inputs_warm(task.windows.subset(sl), utility, warm)
        stats.add(solutions, warm.steps >= 0)
        parts.append(inputs)
        runs_b, t_b = runs[sl], t[sl]
        a += size
    return PairInputs.concat(parts), stats


def format_float(x: float) -> str:
    """A float at full precision with at least 6 decimals: ``repr`` (the shortest exact form), padded.

    ``0.5`` is written ``0.500000`` (exact) so that a reader cannot mistake it for a rounded value;
    forms without a 6-digit fraction (``1e-10``) are written with 17 significant digits.
    """
    s = repr(float(x))
    if s in ("nan", "inf", "-inf"):
        return s
    mantissa, _, exponent = s.partition("e")
    fraction = mantissa.partition(".")[2]
    if len(fraction) >= 6:
        return s
    if not exponent:
        return mantissa + "0" * (6 - len(fraction))
    return f"{float(x):.16e}"


def format_floats(values: object) -> list[str]:
    """:func:`format_float` of every value of a 1-D array (the same strings, without a call per value)."""
    floats = np.asarray(values, dtype=float).ravel().tolist()
    if not floats:
        return []
    out = repr(floats)[1:-1].split(", ")  # the reprs of the floats, made in one call
    for i, text in enumerate(out):
        # the common case, a plain decimal with >= 6 fraction digits, is its own repr
        if "e" in text or len(text) - text.find(".") <= 6:
            out[i] = format_float(float(text))
    return out


def _format_cell(value: object) -> str:
    """A key cell as :func:`write_predictions_csv` writes it (str as is, int in decimal, else :func:`format_float`)."""
    if isinstance(value, str):
        return value
    return str(value) if isinstance(value, int) else format_float(value)  # type: ignore[arg-type]


def write_predictions_csv(tables: Sequence[PredictionTable], path: str | os.PathLike[str], ego_id: str = "") -> int:
    """Write the rows of ``tables`` (floats at full precision, :func:`format_float`); returns rows.

    The same text as writing :meth:`PredictionTable.rows` cell by cell, formatted a column at a time.
    ``ego_id``: that track is the AV (``predict --ego-id``): two more columns, :data:`EGO_COLUMNS`,
    P(pass) if the ego yields / continues, on its pairs as the interacting vehicle (``nan`` on the
    others); the contract's columns are unchanged.
    """
    with open(path, "w", newline="", encoding="utf-8") as f:
        return write_predictions(tables, f, ego_id)


def predictions_csv_bytes(tables: Sequence[PredictionTable], ego_id: str = "") -> tuple[bytes, int]:
    """The bytes :func:`write_predictions_csv` writes (UTF-8, csv line ends) and the number of rows."""
    buf = io.StringIO(newline="")
    n = write_predictions(tables, buf, ego_id)
    return buf.getvalue().encode("utf-8"), n


def write_predictions(tables: Sequence[PredictionTable], f: TextIO, ego_id: str = "") -> int:
    """The CSV of :func:`write_predictions_csv` into an open text file (opened with ``newline=""``).

    The cells are those of :meth:`PredictionTable.rows` (the node's rows), formatted a column at a time.
    """
    n = 0
    w = csv.writer(f)
    w.writerow((*CSV_COLUMNS, *EGO_COLUMNS) if ego_id else CSV_COLUMNS)
    options = RowOptions(ego_id=ego_id)
    for table in tables:
        cols = _csv_columns(table, ego_id) if _columns_direct(table) else _row_columns(table.rows(options), ego_id)
        if not cols or not cols[0]:
            continue
        w.writerows(zip(*cols, strict=True))
        n += len(cols[0])
    return n


def _columns_direct(table: PredictionTable) -> bool:
    """Whether the CSV's value columns are the prediction's own arrays (every :data:`FLOAT_FIELDS` one of them)."""
    pred = table.prediction
    return pred is not None and bool(table.keys) and all(c in value_fields(pred) for c in (*FLOAT_FIELDS, *EGO_COLUMNS))


def _csv_columns(table: PredictionTable, ego_id: str) -> list[list[str]]:
    """The CSV's cells of ``table`` column by column from its arrays: the cells of its rows
    (:func:`_row_columns` of :meth:`PredictionTable.rows`), without a dict per row."""
    pred, keys = table.prediction, table.keys
    n = len(keys)
    cols = [[table.file] * n, [_format_cell(k.t_ms) for k in keys], [_format_cell(k.target_id) for k in keys],
            [_format_cell(k.interacting_id) for k in keys]]
    cols += [format_floats(getattr(pred, c)[:n]) for c in FLOAT_FIELDS]
    if ego_id:  # nan where the interacting vehicle is not the ego (its rows have no conditional fields)
        mine = np.array([k.interacting_id == ego_id for k in keys], dtype=bool)
        cols += [format_floats(np.where(mine, getattr(pred, c)[:n], math.nan)) for c in EGO_COLUMNS]
    return cols


def _row_columns(rows: list[dict[str, object]], ego_id: str) -> list[list[str]]:
    """The CSV's cells of some rows (:meth:`PredictionTable.rows`), column by column."""
    if not rows:
        return []
    cols = [[str(row["file"]) for row in rows]]
    cols += [[_format_cell(row[c]) for row in rows] for c in ("timestamp_ms", "target_id", "interacting_id")]
    cols += [format_floats([row[c] for row in rows]) for c in FLOAT_FIELDS]
    if ego_id:  # nan where the interacting vehicle is not the ego (its rows have no conditional fields)
        cols += [format_floats([row.get(c, math.nan) for row in rows]) for c in EGO_COLUMNS]
    return cols


def write_trajectories_csv(tables: Sequence[PredictionTable], path: str | os.PathLike[str], model: ModelFile,
                           output: ModeOutput, paths: dict[str, ReferencePath],
                           positions: dict[tuple[str, int], tuple[float, float]] | None = None) -> int:
    """Write the modes of ``tables`` (:data:`TRAJECTORY_COLUMNS`); returns the rows.

    The modes are the forecasts the node publishes (:func:`cpt_predictor.forecast.driver_model.window_modes`
    with ``model``'s mode parameters, every ``output.step_s`` for ``output.horizon_s``), ``s`` along each
    pair's merging path and (x, y) on ``paths`` (the zones' forecast paths, :func:`.modes.forecast_paths`)
    with the target's present lateral offset from its position in ``positions`` ((target id, timestamp_ms)
    -> (x, y); none: on the path).  The pair-frames are those of the predictions CSV, in its order; per
    pair-frame the pass mode's rows, then the yield mode's.  Floats as in the predictions CSV
    (:func:`format_float`).
    """
    from cpt_predictor.formats.modes import forecast_modes, mode_points

    n, step = output.steps, float(output.step_s)
    ks = [str(k) for k in range(1, n + 1)]
    ts = format_floats(np.round(np.arange(1, n + 1) * step, 9))  # k step to the ns: 0.3, not 0.30000000000000004
    n_rows = 0
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(TRAJECTORY_COLUMNS)
        for table in tables:
            pred, win = table.prediction, table.windows
            if pred is None or win is None or not table.keys:
                continue
            P = len(table.keys)
            zones = [k.zone_id for k in table.keys]
            xy_now = np.array([(positions or {}).get((str(k.target_id), int(k.t_ms)), (np.nan, np.nan))
                               for k in table.keys], dtype=float).reshape(P, 2)
            fm = forecast_modes(win, model, output, paths, zones, xy_now)
            s_pass, s_yield, d_now = fm.s_pass, fm.s_yield, fm.d_now
            probs = {"pass": format_floats(pred.p_pass[:P]), "yield": format_floats(pred.p_yield[:P])}
            text: dict[str, tuple[list[str], list[str], list[str]]] = {}
            for d, s in (("pass", s_pass), ("yield", s_yield)):
                xy = np.full((P, n, 2), np.nan)
                for zone in set(zones):
                    rows = np.array([i for i, z in enumerate(zones) if z == zone])
                    if zone in paths:
                        xy[rows] = mode_points(paths[zone], s[rows], d_now[rows], step)
                # row-major: pair i, step k at i * n + k
                text[d] = (format_floats(s), format_floats(xy[..., 0]), format_floats(xy[..., 1]))
            for i, key in enumerate(table.keys):
                head = [table.file, _format_cell(key.t_ms), _format_cell(key.target_id),
                        _format_cell(key.interacting_id)]
                for d in ("pass", "yield"):
                    p, (s_t, x_t, y_t) = probs[d][i], text[d]
                    w.writerows([*head, d, p, ks[k], ts[k], s_t[i * n + k], x_t[i * n + k], y_t[i * n + k]]
                                for k in range(n))
            n_rows += 2 * n * P
    return n_rows

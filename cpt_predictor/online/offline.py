"""Offline prediction over recorded track files: the predictor core fed from a CSV.

``cpt-predictor predict`` and the node share :class:`~cpt_predictor.online.predictor.Predictor` and
:func:`~cpt_predictor.pair.pair_model.predict_windows`; this module only replays a track file frame by
frame (every distinct timestamp is a frame, all objects seen at it are its states) and writes the
rows.  Path assignment is precomputed per track with the time-series trackers
(:func:`~cpt_predictor.online.scene_predictor.track_assignments`), which give the same results as the
node's online trackers; the utilities are computed in tasks of about :data:`BATCH` pair-frames
(whole frames), handed to a pool of processes while the replay goes on, which gives the same numbers
as computing them frame by frame: the solver treats every problem on its own, cold-started from a
deterministic initial guess (see the tests).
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
from cpt_predictor.formats.prediction_document import EGO_FIELDS, FLOAT_FIELDS
from cpt_predictor.formats.prediction_rows import PairKey, RowOptions, prediction_rows
from cpt_predictor.model.model_file import ModelFile
from cpt_predictor.online.predictor import FrameResult, ObjectState, Predictor, PredictorConfig
from cpt_predictor.online.scene_predictor import predictor_for_zones, track_assignments
from cpt_predictor.pair.pair_model import PairInputs, PairPrediction, PairWindows, pair_inputs, predict_from_inputs
from cpt_predictor.scene.conflicts import ConflictZone

#: The columns of ``cpt-predictor predict`` (the evaluation issue's CSV contract): the keys, then the
#: prediction's values (:data:`~cpt_predictor.formats.prediction_document.FLOAT_FIELDS`, as in the node's document).
CSV_COLUMNS = ("file", "timestamp_ms", "target_id", "interacting_id", *FLOAT_FIELDS)
#: The columns ``predict --ego-id`` adds (after the contract's).
EGO_COLUMNS = EGO_FIELDS
#: Pair-frames per utility task (whole frames).  Small enough that the workers start while the replay
#: goes on and share the load evenly, large enough that per-call overhead does not matter: on
#: DR_USA_Roundabout_FT 000 with 2 workers, 64: 3.1 s, 128: 2.4 s, 256: 2.6 s, 512: 3.1 s (noisy).
BATCH = 256
#: The columns of ``predict --trajectories``: per pair-frame, its two modes (``decision`` ``pass`` then
#: ``yield``, with the model's probability of that decision), one row per step k = 1..N at ``t_s`` = k dt
#: after ``timestamp_ms``; ``s`` is T's arc length along its path (m, relative to the conflict point).
TRAJECTORY_COLUMNS = ("file", "timestamp_ms", "target_id", "interacting_id", "decision", "probability", "k", "t_s",
                      "s")


@dataclass
class PredictionTable:
    """The predictions of one track file: one key and one prediction per active pair and frame."""

    file: str
    keys: list[PairKey]
    prediction: PairPrediction | None
    frames: int = 0
    rejected: Counter[str] = field(default_factory=Counter)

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
    predictor: Predictor, zones: Sequence[ConflictZone], tracks: TrackTable
) -> Iterator[tuple[int, list[PairKey], PairWindows | None]]:
    """Feed a track table frame by frame through ``predictor`` (the core for ``zones``), as the node does.

    Yields per frame (timestamp_ms, its pair keys, their windows or None); ``predictor.rejected`` counts
    what the core refused.
    """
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
) -> PredictionTable:
    """Predictions for every active pair and frame of one track table, the numbers the node publishes.

    The replay runs in this process; whole frames are grouped into tasks of about ``batch`` pairs,
    each solved as one batch, and handed to ``executor`` as soon as they fill, so the solving
    overlaps the replay.  The utility solver treats every problem on its own, so a pair's numbers do
    not depend on its batch (``test_offline_batches`` and the node equivalence tests check it bit for
    bit).  Pairs whose utilities could not be computed are dropped and counted
    (``rejected["utility_failed"]``), as in the node.
    """
    if batch < 1:
        raise ValueError(f"batch = {batch!r} must be >= 1")
    keys: list[PairKey] = []
    results: list[Future[PairInputs] | PairInputs] = []
    task: list[PairWindows] = []
    size = n_frames = 0
    predictor = predictor_for_zones(zones, config)

    def flush() -> None:
        nonlocal task, size
        if task:
            results.append(_frames_inputs(task, model.utility) if executor is None
                           else executor.submit(_frames_inputs, task, model.utility))
        task, size = [], 0

    for _, frame_keys, windows in replayed_frames(predictor, zones, tracks):
        n_frames += 1
        if windows is None:
            continue
        if size and size + len(windows) > batch:
            flush()
        keys.extend(frame_keys)
        task.append(windows)
        size += len(windows)
    flush()
    rejected = Counter(predictor.rejected)
    prediction = None
    if results:
        inputs = PairInputs.concat([r.result() if isinstance(r, Future) else r for r in results])
        prediction = predict_from_inputs(inputs, model.cpt, model.interaction, model.route)
        ok = np.isfinite(prediction.p_pass)
        if not ok.all():
            rejected["utility_failed"] += int((~ok).sum())
            keep = np.flatnonzero(ok)
            keys = [keys[i] for i in keep]
            prediction = prediction.subset(keep)
    return PredictionTable(file=file, keys=keys, prediction=prediction, frames=n_frames, rejected=rejected)


def _frames_inputs(frames: list[PairWindows], utility: ModelFile | object) -> PairInputs:
    """One task: the inputs of several frames, solved as one batch (the solver is batch-independent)."""
    return pair_inputs(PairWindows.concat(frames), utility)  # type: ignore[arg-type]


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
        rows = table.rows(options)
        if not rows:
            continue
        cols = [[row["file"] for row in rows]]
        cols += [[_format_cell(row[c]) for row in rows] for c in ("timestamp_ms", "target_id", "interacting_id")]
        cols += [format_floats([row[c] for row in rows]) for c in FLOAT_FIELDS]
        if ego_id:  # nan where the interacting vehicle is not the ego (its rows have no conditional fields)
            cols += [format_floats([row.get(c, math.nan) for row in rows]) for c in EGO_COLUMNS]
        w.writerows(zip(*cols, strict=True))
        n += len(rows)
    return n


def write_trajectories_csv(tables: Sequence[PredictionTable], path: str | os.PathLike[str], dt: float) -> int:
    """Write the modes of ``tables`` (:data:`TRAJECTORY_COLUMNS`; ``dt``: the model's mode step,
    :func:`~cpt_predictor.pair.pair_model.mode_dt`); returns the rows.

    The pair-frames are those of the predictions CSV, in its order; per pair-frame the pass mode's N
    rows, then the yield mode's.  Floats as in the predictions CSV (:func:`format_float`).
    """
    n_rows = 0
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(TRAJECTORY_COLUMNS)
        for table in tables:
            pred = table.prediction
            if pred is None or not table.keys:
                continue
            P, n = len(table.keys), int(np.shape(pred.s_pass)[1])
            if n == 0:
                continue
            ks = [str(k) for k in range(1, n + 1)]
            # k dt rounded to the nanosecond: 0.3, not the product's 0.30000000000000004
            ts = format_floats(np.round(np.arange(1, n + 1) * float(dt), 9))
            probs = {"pass": format_floats(pred.p_pass[:P]), "yield": format_floats(pred.p_yield[:P])}
            modes = {"pass": np.asarray(pred.s_pass)[:P], "yield": np.asarray(pred.s_yield)[:P]}
            s_text = {d: format_floats(m) for d, m in modes.items()}  # row-major: pair i, step k at i * n + k
            for i, key in enumerate(table.keys):
                head = [table.file, _format_cell(key.t_ms), _format_cell(key.target_id),
                        _format_cell(key.interacting_id)]
                for d in ("pass", "yield"):
                    p, s = probs[d][i], s_text[d]
                    w.writerows([*head, d, p, ks[k], ts[k], s[i * n + k]] for k in range(n))
            n_rows += 2 * n * P
    return n_rows

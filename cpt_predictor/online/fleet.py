"""Offline prediction over many recordings: one task per track file, one predictions CSV per file.

``cpt-predictor predict`` with several ``--tracks`` hands every file to the trainer's executor
(:func:`cpt_predictor.training.make_executor`: local processes, or a Dask cluster with a scheduler
address) as one task, :func:`predict_file`.  Inside a task the file is predicted in that one process
(``--workers 1`` semantics: no pool inside a pool), so a task's CSV is byte for byte what
``predict`` writes for that file alone (the utility solver is batch and process independent, see
:mod:`cpt_predictor.online.offline`).  A task returns its CSV as bytes and this process writes it:
the workers need to read the map and the track files, not to share the output directory.

A file that fails (missing, unreadable, a bug) is a failed task with its message, never an
exception that stops the others; :func:`predict_files` writes every other output.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass
from pathlib import Path

from cpt_predictor.model.model_file import ModelFile
from cpt_predictor.online.predictor import PredictorConfig

#: What follows an input's name (:func:`~cpt_predictor.online.offline.track_file_name`) in its output's name.
OUTPUT_SUFFIX = ".predictions.csv"


@dataclass(frozen=True)
class FleetJob:
    """What every file's task shares: the map (or a reference-path YAML on it), the model, the settings."""

    map_path: str
    model: ModelFile
    config: PredictorConfig
    paths: str | None = None
    #: ``predict --ego-id``: that track is the AV (two more columns).
    ego_id: str = ""


@dataclass
class FileResult:
    """One file's task: its CSV (``data``) and numbers, or ``error`` (then ``data`` is empty)."""

    track_path: str
    data: bytes = b""
    rows: int = 0
    frames: int = 0
    pair_frames: int = 0
    recorded_s: float = 0.0
    seconds: float = 0.0
    error: str | None = None


@dataclass
class FileOutcome:
    """What :func:`predict_files` did with one input: ``status`` ``written``, ``unchanged`` or ``failed``."""

    result: FileResult
    out_path: Path
    status: str
    message: str = ""


def output_path(out_dir: str | os.PathLike[str], track_path: str | os.PathLike[str]) -> Path:
    """``<out_dir>/<input name without .csv>.predictions.csv``."""
    from cpt_predictor.online.offline import track_file_name

    return Path(out_dir) / f"{track_file_name(track_path)}{OUTPUT_SUFFIX}"


def output_paths(out_dir: str | os.PathLike[str], track_paths: Sequence[str]) -> list[Path]:
    """:func:`output_path` of every input; ``ValueError`` naming the inputs if two would share an output."""
    outs = [output_path(out_dir, p) for p in track_paths]
    by_out: dict[Path, list[str]] = {}
    for p, o in zip(track_paths, outs, strict=True):
        by_out.setdefault(o, []).append(str(p))
    clashes = {o: ps for o, ps in by_out.items() if len(ps) > 1}
    if clashes:
        text = "; ".join(f"{', '.join(ps)} -> {o.name}" for o, ps in clashes.items())
        raise ValueError(f"several inputs would write the same output (outputs are named after the input's file "
                         f"name): {text}; rename them or run predict once per group")
    return outs


#: Per worker process: the scene of each (map, reference-path file), loaded once.
_SCENES: dict[tuple[str, str | None], object] = {}


def _scene(map_path: str, paths: str | None):  # a Scene
    key = (map_path, paths)
    if key not in _SCENES:
        from cpt_predictor.scene.scene import Scene

        _SCENES[key] = Scene.from_yaml(paths, map_path=map_path) if paths else Scene.from_map(map_path)
    return _SCENES[key]


def predict_file(job: FleetJob, track_path: str) -> FileResult:
    """One task: predict one track file in this process and return its CSV; an error is returned, not raised.

    (Returned rather than raised: an exception type whose constructor takes other arguments than its
    message, like ``TrackFileError``, would not survive the trip back from a worker process.)
    """
    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.online.offline import predict_tracks, predictions_csv_bytes, track_file_name

    t0 = time.perf_counter()
    try:
        scene = _scene(job.map_path, job.paths)
        tracks = read_tracks(track_path)
        table = predict_tracks(scene.zones, job.model, tracks, track_file_name(track_path), job.config, None)
        data, rows = predictions_csv_bytes([table], job.ego_id)
        span = (tracks.timestamp_ms.max() - tracks.timestamp_ms.min()) / 1000.0 if len(tracks) else 0.0
    except Exception as exc:  # noqa: BLE001 - reported with the file's name, the other files go on
        return FileResult(str(track_path), seconds=time.perf_counter() - t0, error=_describe(exc))
    return FileResult(str(track_path), data=data, rows=rows, frames=table.frames, pair_frames=len(table),
                      recorded_s=float(span), seconds=time.perf_counter() - t0)


def _describe(exc: BaseException) -> str:
    """An error's message as the command line prints it (the type too unless it is a plain input error)."""
    if isinstance(exc, (ValueError, OSError)) or getattr(exc, "user_facing", False):
        return str(exc) or type(exc).__name__
    return f"{type(exc).__name__}: {exc}"


def file_results(job: FleetJob, track_paths: Sequence[str], executor: Executor | None) -> Iterator[FileResult]:
    """:func:`predict_file` of every input, one task each on ``executor`` (None: here, in order), as they finish."""
    if executor is None:
        for p in track_paths:
            yield predict_file(job, str(p))
        return
    futures = {executor.submit(predict_file, job, str(p)): str(p) for p in track_paths}
    for f in as_completed(futures):
        try:
            yield f.result()
        except Exception as exc:  # noqa: BLE001 - a lost worker or a broken pool: this file failed
            yield FileResult(futures[f], error=_describe(exc))


def write_output(data: bytes, path: Path, force: bool = False) -> str:
    """Write ``data`` to ``path`` (through a temporary file, so a reader never sees half a file).

    Returns ``written`` or ``unchanged`` (the file already holds exactly ``data``); an existing file with
    other contents raises ``FileExistsError`` unless ``force``.
    """
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a directory")
    if path.exists() and not force:
        if path.read_bytes() == data:
            return "unchanged"
        raise FileExistsError(f"{path} exists with other contents (--force overwrites it)")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return "written"


def predict_files(
    job: FleetJob,
    track_paths: Sequence[str],
    out_dir: str | os.PathLike[str],
    executor: Executor | None = None,
    force: bool = False,
    on_outcome: Callable[[FileOutcome], None] | None = None,
) -> list[FileOutcome]:
    """Predict every track file and write ``<out_dir>/<name>.predictions.csv`` for each, in input order.

    ``out_dir`` is created if missing.  A file that fails, or whose output exists with other contents
    (without ``force``), is a ``failed`` outcome with its message; the others are written.
    ``on_outcome`` is called as each file finishes (the command's progress bar).
    """
    outs = dict(zip(map(str, track_paths), output_paths(out_dir, track_paths), strict=True))
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    done: dict[str, FileOutcome] = {}
    for result in file_results(job, track_paths, executor):
        out = outs[result.track_path]
        if result.error is not None:
            outcome = FileOutcome(result, out, "failed", result.error)
        else:
            try:
                outcome = FileOutcome(result, out, write_output(result.data, out, force))
            except OSError as exc:
                outcome = FileOutcome(result, out, "failed", str(exc))
        result.data = b""  # written: do not keep every file's CSV in memory
        done[result.track_path] = outcome
        if on_outcome is not None:
            on_outcome(outcome)
    return [done[str(p)] for p in track_paths]

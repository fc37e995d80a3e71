"""Save and load a :class:`~cpt_predictor.data.frames.FrameSet` as a compressed ``.npz`` file.

Lets ``cpt-predictor evaluate`` reuse frames extracted once (``--save-frames`` / ``--frames``).
One array per FrameSet field, under ``PREFIX + name`` (the field ``file`` would clash with
``numpy.savez``'s own argument); nothing else is stored.  Frames derived
from licensed recordings stay licensed: keep such files out of the repository.
"""

from __future__ import annotations

import os
from dataclasses import fields
from pathlib import Path

import numpy as np

from cpt_predictor.data.frames import FrameSet

#: Key prefix of the arrays in a frames file.
PREFIX = "frameset_"


class FramesFileError(ValueError):
    """A frames file is missing, unreadable or lacks a FrameSet field."""


def save_frames(frames: FrameSet, path: str | os.PathLike[str]) -> Path:
    """Write every field of ``frames`` to ``path`` (``.npz``, compressed); returns the path."""
    path = Path(path)
    np.savez_compressed(path, **{PREFIX + f.name: getattr(frames, f.name) for f in fields(FrameSet)})
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def load_frames(path: str | os.PathLike[str]) -> FrameSet:
    """Read a FrameSet written by :func:`save_frames`; :class:`FramesFileError` names the file and missing field."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            names = [f.name for f in fields(FrameSet)]
            optional = {f.name for f in fields(FrameSet) if f.default is None}  # added later; older files lack them
            missing = [n for n in names if PREFIX + n not in data.files and n not in optional]
            if missing:
                raise FramesFileError(f"{path}: not a FrameSet file, missing field(s) {', '.join(missing)}")
            arrays = {n: data[PREFIX + n] for n in names if PREFIX + n in data.files}
    except FramesFileError:
        raise
    except (OSError, ValueError) as exc:
        raise FramesFileError(f"{path}: cannot read frames file: {exc}") from exc
    try:
        return FrameSet(**arrays)
    except ValueError as exc:
        raise FramesFileError(f"{path}: inconsistent FrameSet: {exc}") from exc

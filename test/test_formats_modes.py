"""A pair's two modes in the map: positions on the merging path, probabilities, failed trajectories left out."""

from __future__ import annotations

import numpy as np
import pytest

from cpt_predictor.formats.modes import Mode, frame_modes
from cpt_predictor.scene.reference_path import ReferencePath


def _path() -> ReferencePath:
    """A straight path along x with its conflict point at x = 50 (s = x - 50)."""
    return ReferencePath(np.column_stack([np.linspace(0.0, 100.0, 21), np.zeros(21)]), s_origin=50.0)


def test_modes_lie_on_the_path_with_the_decisions_probabilities():
    k = np.arange(1, 31)
    s_pass = np.vstack([-20.0 + 1.0 * k, -10.0 + 0.5 * k])
    s_yield = np.vstack([-20.0 + 0.3 * k, np.full(30, np.nan)])  # the second pair's yield solve failed
    modes = frame_modes({"z": _path()}, ["z", "z"], s_pass, s_yield, np.array([0.7, 0.2]), np.array([0.3, 0.8]), 0.1)
    assert [[m.decision for m in ms] for ms in modes] == [["pass", "yield"], ["pass"]]
    first = modes[0][0]
    assert first.probability == 0.7 and modes[0][1].probability == 0.3 and first.dt == 0.1
    np.testing.assert_allclose(first.x, 50.0 + s_pass[0], atol=1e-3)  # on the path, to the millimetre
    np.testing.assert_allclose(first.y, 0.0, atol=1e-9)
    np.testing.assert_allclose(first.s, s_pass[0], atol=5e-4)
    assert all(abs(h) < 1e-4 for h in first.heading)


def test_a_zone_without_a_path_or_no_modes_gives_none():
    s = np.zeros((1, 30))
    assert frame_modes({}, ["z"], s, s, np.array([0.5]), np.array([0.5]), 0.1) == [[]]
    half = np.array([0.5])
    assert frame_modes({"z": _path()}, ["z"], np.zeros((1, 0)), np.zeros((1, 0)), half, half, 0.1) == [[]]


def test_a_mode_holds_read_only_arrays_and_compares_by_its_numbers():
    k = np.arange(1, 31)
    modes = frame_modes({"z": _path()}, ["z", "z"], np.vstack([-20.0 + k, -10.0 + k]), np.vstack([-20.0 + 0.3 * k] * 2),
                        np.array([0.7, 0.2]), np.array([0.3, 0.8]), 0.1)
    first = modes[0][0]
    assert all(isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (30,) and not a.flags.writeable
               for a in (first.s, first.x, first.y, first.heading))
    with pytest.raises(ValueError):
        first.x[0] = 1.0  # a view of the frame's arrays: nobody changes another mode's numbers
    with pytest.raises(AttributeError):
        first.probability = 0.5  # type: ignore[misc]
    # made from any sequence of numbers, equal by value; not equal when one number differs
    again = Mode(first.decision, first.probability, first.dt, tuple(first.s.tolist()), list(first.x), first.y.copy(),
                 tuple(first.heading.tolist()))
    assert again == first and not (again != first) and again.x.flags.writeable is False
    other = Mode(first.decision, first.probability, first.dt, first.s, first.x + 0.001, first.y, first.heading)
    assert other != first and modes[0][1] != first
    assert first.document()["x"] == first.x.tolist() and type(first.document()["x"][0]) is float

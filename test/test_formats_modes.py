"""A pair's two modes in the map: positions on the merging path, probabilities, failed trajectories left out."""

from __future__ import annotations

import numpy as np

from cpt_predictor.formats.modes import frame_modes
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

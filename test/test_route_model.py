"""The interacting vehicle's route: exits of a path, I's cues against them, the exit hazard and its fit."""

import numpy as np
import pytest

from cpt_predictor.data.passages import route_model_data
from cpt_predictor.model.route import RouteParameters, exit_probability, fold_route, hazard_design
from cpt_predictor.pair.route_fit import fit_route, route_nll
from cpt_predictor.scene.reference_path import ReferencePath
from cpt_predictor.scene.routes import MAX_EXITS, exit_from_polyline, route_features

# a straight "ring" along x, the conflict point at x = 60 (s = 0); an exit branching off to the right at x = 40
PATH = ReferencePath(np.column_stack([np.linspace(0.0, 80.0, 81), np.zeros(81)]), s_origin=60.0)
EXIT = exit_from_polyline(PATH, np.column_stack([np.linspace(40.0, 55.0, 16), -np.linspace(0.0, 8.0, 16) ** 1.2]))


def test_an_exit_knows_its_branch_point_side_and_lateral_offset():
    assert EXIT.s == pytest.approx(-20.0) and EXIT.side == -1.0
    assert EXIT.lateral_at(-30.0) == 0.0 and EXIT.lateral_at(-10.0) < -2.0


def window(s_now, d_now, d_rate=0.0, v=5.0, w=10):
    """(s, d, v) windows of one vehicle driving at ``v`` m/s along the path, drifting sideways at ``d_rate`` m/s."""
    k = np.arange(-w + 1, 1) * 0.1
    return (s_now + v * k)[None, :], (d_now + d_rate * k)[None, :], np.full((1, w), v)


def test_route_features_gap_outward_heading_and_between():
    s, d, v = window(-25.0, -1.0, d_rate=-1.0)
    f = route_features([EXIT], s, d, v)
    assert f.gap.shape == (1, MAX_EXITS) and f.gap[0, 0] == pytest.approx(5.0) and np.isinf(f.gap[0, 1])
    assert f.outward[0] == pytest.approx(1.0) and f.heading[0] > 0.1  # to the right: toward the exit
    assert np.isnan(f.between[0])  # the exit has not diverged yet
    past = route_features([EXIT], *window(-14.0, EXIT.lateral_at(-14.0)))
    assert past.between[0] == pytest.approx(0.0, abs=1e-9)  # on the exit's centerline
    gone = route_features([EXIT], *window(-5.0, 0.0))  # 15 m past the branch point: no candidate left
    assert not gone.has_exit[0] and route_features([], s, d, v).gap[0, 0] == np.inf


def test_exit_probability_is_zero_without_exits_and_combines_the_hazards():
    params = RouteParameters(intercept=0.5)
    none = exit_probability(np.full((2, MAX_EXITS), np.inf), np.zeros((2, 3)), np.full(2, 5.0), params)
    assert (none == 0).all()
    gap = np.full((1, MAX_EXITS), np.inf)
    gap[0, :2] = [5.0, 20.0]
    h = 1 / (1 + np.exp(-0.5))
    q = exit_probability(gap, np.zeros((1, 3)), np.array([0.0]), params)
    assert q[0] == pytest.approx(1 - (1 - h) ** 2)
    assert exit_probability(gap, np.zeros((1, 3)), np.array([0.0]), None)[0] == 0.0
    assert fold_route(np.array([0.2]), np.array([0.5]))[0] == pytest.approx(0.6)


class Samples:
    """Route samples of vehicles driving along PATH: some take the exit (drifting right), the others stay."""

    def __init__(self, n=600, seed=0):
        rng = np.random.default_rng(seed)
        leaves = rng.random(n) < 0.5
        s_now = rng.uniform(-45.0, -12.0, n)
        drift = np.where(leaves, -rng.uniform(0.5, 1.5, n), rng.uniform(-0.2, 0.3, n))
        d_now = np.where(leaves, -1.5, 1.5) + rng.normal(0, 0.7, n)
        k = np.arange(-9, 1) * 0.1
        self.s = s_now[:, None] + 6.0 * k[None, :]
        self.d = d_now[:, None] + drift[:, None] * k[None, :]
        self.v = np.full((n, 10), 6.0)
        self.zone_id = np.full(n, "z")
        self.leaves = leaves
        self.s_leave = np.where(leaves, -18.0, np.nan)

    def __len__(self):
        return len(self.leaves)


def test_the_fit_learns_the_lateral_cues_and_its_gradient_is_exact():
    data = route_model_data(Samples(), {"z": (EXIT,)})
    assert data.taken[data.leaves].any(axis=1).all()
    params = fit_route(data)
    assert params.outward > 0.5  # drivers who hold to the exit's side take it
    q = exit_probability(data.exit_gap, data.exit_cues, data.speed, params)
    assert np.mean((q > 0.5) == data.leaves) > 0.85
    coef = np.linspace(-0.5, 0.5, len(RouteParameters.coefficient_names()))
    loss, grad = route_nll(coef, data)
    eps = 1e-6
    fd = [(route_nll(coef + eps * e, data)[0] - route_nll(coef - eps * e, data)[0]) / (2 * eps)
          for e in np.eye(coef.size)]
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-8)
    assert hazard_design(data.exit_gap, data.exit_cues, data.speed).shape == (len(data), MAX_EXITS, coef.size)

"""Who reaches the conflict point first: run ends, arrival times and the labels of any pair (synthetic tracks)."""

import numpy as np

from cpt_predictor.data.cases import PathTrack
from cpt_predictor.data.passages import (
    BOTH_REACH,
    ENDS,
    INTERACTING_LEAVES,
    LEAVES,
    REACHES,
    PassageTable,
    pair_passages,
    path_runs,
    route_samples,
)


def track(tid, s, on=None, t0=0):
    """A vehicle on one path: samples every 100 ms from ``t0`` with arc lengths ``s``."""
    s = np.asarray(s, dtype=float)
    on = np.ones(s.size, bool) if on is None else np.asarray(on, bool)
    t = t0 + 100 * np.arange(s.size, dtype=np.int64)
    return PathTrack(tid, t, on, s, np.zeros(s.size), np.full(s.size, 5.0))


def test_runs_reach_leave_or_end_and_arrivals_are_interpolated():
    reach = path_runs(track(1, np.linspace(-10.0, 1.0, 12)))  # s = 0 at the 11th sample, 1.0 s
    assert reach.end[0] == REACHES and np.isclose(reach.arrive_ms[0], 1000.0)
    s = np.linspace(-20.0, -9.0, 12)
    on = np.r_[np.ones(8, bool), np.zeros(4, bool)]  # off the path for good while its track goes on
    leave = path_runs(track(2, s, on))
    assert leave.end[0] == LEAVES and leave.end_ms[0] == 700.0 and np.isnan(leave.arrive_ms[0])
    ends = path_runs(track(3, np.linspace(-20.0, -10.0, 5)))
    assert ends.end[0] == ENDS and ends.end_ms[0] == 400.0
    assert (reach.end[reach.s >= 0] == -1).all()  # past the CP: not on a run before it


def table(*entries):
    return PassageTable({(z, role, tid): path_runs(pt) for z, role, tid, pt in entries})


def test_pair_labels_target_first_interacting_first_and_interacting_leaves():
    t_early = track(1, np.linspace(-10.0, 2.0, 13))          # T reaches the CP at 1.0 s
    i_late = track(2, np.linspace(-30.0, 3.0, 34))           # I at 3.0 s: T passes
    i_first = track(3, np.linspace(-5.0, 5.0, 11))           # I at 0.5 s: T yields
    i_exit = track(4, np.linspace(-30.0, -20.0, 11), np.r_[np.ones(6, bool), np.zeros(5, bool)])  # leaves
    tab = table(("z", "merging", 1, t_early), ("z", "circulating", 2, i_late), ("z", "circulating", 3, i_first),
                ("z", "circulating", 4, i_exit))
    lab = pair_passages(tab, ["z", "z", "z", "z"], [1, 1, 1, 9], [2, 3, 4, 2], [0, 0, 0, 0])
    assert lab.labelled.tolist() == [True, True, True, False]
    assert lab.label_pass[:3].tolist() == [True, False, True]
    assert lab.category[:3].tolist() == [BOTH_REACH, BOTH_REACH, INTERACTING_LEAVES]
    np.testing.assert_allclose(lab.time_to_passage_s[:3], [1.0, 0.5, 1.0])


def test_route_samples_are_windows_of_runs_with_a_known_end():
    i_reach = track(2, np.linspace(-30.0, 3.0, 34))
    i_exit = track(4, np.linspace(-40.0, -20.0, 21), np.r_[np.ones(16, bool), np.zeros(5, bool)])
    tab = table(("z", "circulating", 2, i_reach), ("z", "circulating", 4, i_exit), ("z", "merging", 1, i_reach))
    rs = route_samples(tab, "f.csv", window=10, stride=1)
    assert set(rs.track_id.tolist()) == {2, 4} and rs.s.shape[1] == 10
    assert rs.leaves[rs.track_id == 4].all() and not rs.leaves[rs.track_id == 2].any()
    np.testing.assert_allclose(rs.s_leave[rs.track_id == 4], -40.0 + 15.0)
    assert (rs.s[:, -1] < 0).all()

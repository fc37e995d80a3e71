from __future__ import annotations

import numpy as np
import pytest

from cpt_predictor.data.cases import InteractionCase
from cpt_predictor.data.frames import FrameSet, frames_from_cases, n_frames


def case(n: int, n_before: int, label_pass: bool, t0: int = 1000, target: int = 1, inter: int = 2,
         stop_line_s: float = float("nan")) -> InteractionCase:
    """A case of n samples whose first arrival falls 50 ms after sample n_before - 1."""
    t = t0 + 100 * np.arange(n, dtype=np.int64)
    first = t0 + 100 * (n_before - 1) + 50.0
    later = first + 700.0
    k = np.arange(n, dtype=float)
    return InteractionCase(
        file="f.csv", zone_id="z7", target_id=target, interacting_id=inter, label_pass=label_pass, t_ms=t,
        s_T=-30.0 + k, d_T=np.zeros(n), v_T=np.full(n, 10.0) + k, s_I=-40.0 + 2 * k, d_I=np.zeros(n),
        v_I=np.full(n, 20.0) + k,
        t_arrive_T_ms=first if label_pass else later, t_arrive_I_ms=later if label_pass else first,
        stop_line_s=stop_line_s,
    )


def test_frame_count_is_m_minus_9_and_windows_are_trailing():
    c = case(60, 45, True, stop_line_s=-4.0)
    fs = frames_from_cases([c])
    assert len(fs) == 45 - 9 == n_frames(45)
    assert fs.window == 10 and fs.s_T.shape == (36, 10) and fs.v_I.shape == (36, 10)
    # the first window is samples 0..9, the last ends at sample 44 (the last one before the first arrival)
    np.testing.assert_array_equal(fs.s_T[0], c.s_T[:10])
    np.testing.assert_array_equal(fs.s_I[-1], c.s_I[35:45])
    np.testing.assert_array_equal(fs.v_T[3], c.v_T[3:13])
    assert fs.t_ms[0] == c.t_ms[9] and fs.t_ms[-1] == c.t_ms[44]
    # time to first arrival: 50 ms after the last window, +100 ms per earlier window
    np.testing.assert_allclose(fs.time_to_arrival_s[-1], 0.05)
    np.testing.assert_allclose(np.diff(fs.time_to_arrival_s), -0.1)
    assert fs.label_pass.all() and (fs.stop_line_s == -4.0).all()
    assert set(fs.zone_id) == {"z7"} and set(fs.file) == {"f.csv"}
    assert fs.case_index.dtype == np.int64 and fs.t_ms.dtype == np.int64 and fs.label_pass.dtype == bool


def test_frames_of_several_cases_and_stride():
    cases = [case(30, 9, False), case(40, 10, True, target=5), case(50, 25, False, target=6)]
    fs = frames_from_cases(cases)
    np.testing.assert_array_equal(np.bincount(fs.case_index, minlength=3), [0, 1, 16])
    assert list(fs.label_pass) == [True] + [False] * 16
    np.testing.assert_array_equal(np.unique(fs.target_id), [5, 6])
    assert np.isnan(fs.stop_line_s).all()
    fs3 = frames_from_cases(cases, window=5, stride=3)
    np.testing.assert_array_equal(np.bincount(fs3.case_index, minlength=3), [2, 2, 7])
    assert fs3.s_T.shape[1] == 5


def test_uneven_samples_are_rejected():
    c = case(30, 20, True)
    c.t_ms = c.t_ms.copy()
    c.t_ms[5:] += 100
    with pytest.raises(ValueError, match="not evenly spaced"):
        frames_from_cases([c])


def test_subset_and_concat():
    fs = frames_from_cases([case(40, 30, True), case(40, 20, False)])
    a = fs.subset(np.arange(5))
    b = fs.subset(fs.label_pass == False)  # noqa: E712
    assert len(a) == 5 and len(b) == 11 and not b.label_pass.any()
    both = FrameSet.concat([a, b])
    assert len(both) == 16
    np.testing.assert_array_equal(both.s_T[5:], b.s_T)
    assert len(FrameSet.concat([])) == 0
    with pytest.raises(ValueError, match="different windows"):
        FrameSet.concat([fs, frames_from_cases([case(40, 30, True)], window=5)])


def test_empty_and_shape_checks():
    assert len(frames_from_cases([])) == 0
    assert frames_from_cases([case(20, 5, True)]).s_T.shape == (0, 10)
    fs = frames_from_cases([case(40, 30, True)])
    with pytest.raises(ValueError, match="rows"):
        FrameSet(**{**{k: getattr(fs, k) for k in fs.__dataclass_fields__}, "label_pass": fs.label_pass[:-1]})


def test_frames_within_keeps_the_frames_near_the_first_arrival():
    from cpt_predictor.training import frames_within

    fs = frames_from_cases([case(80, 70, True)])  # 61 frames, 6.05 s .. 0.05 s before the first arrival
    near = frames_within(fs, 3.0)
    assert len(near) == 30 and near.time_to_arrival_s.max() <= 3.0
    np.testing.assert_array_equal(near.t_ms, fs.t_ms[-30:])
    assert frames_within(fs, float("inf")) is fs

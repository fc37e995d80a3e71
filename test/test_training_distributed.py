"""Training on a Dask cluster and on a local process pool gives exactly the single-process result.

A ``distributed.LocalCluster`` of two worker processes stands in for a fleet's cluster: the
trainer is given its scheduler address, as ``cpt-predictor train --scheduler ADDR`` does.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from cpt_predictor.model.model_file import default_model_path, load_model
from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario
from cpt_predictor.training import extract_training_data, frame_inputs, make_executor, train

distributed = pytest.importorskip("distributed", reason="the optional extra 'distributed' (requirements.txt)")

#: Two small synthetic roundabout recordings (two extraction tasks); a short proximity grid.
SEEDS = (1, 2)
DURATION_S = 90.0
GRID = (0.0, -10.0)
#: Frames per utility task in the frame_inputs checks (several tasks, so the order of results matters).
CHUNK = 300


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    root = tmp_path_factory.mktemp("distributed")
    tracks = []
    for seed in SEEDS:
        files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=DURATION_S, seed=seed, arrival_rate=0.1)),
                               root / f"seed{seed}")
        tracks.append(str(files["tracks"]))
    return str(files["map"]), tracks


@pytest.fixture(scope="module")
def base():
    return load_model(default_model_path())


@pytest.fixture(scope="module")
def serial(scenario, base):
    """The single-process (workers=1) reference: data, multi-chunk inputs, and a whole training run."""
    map_path, tracks = scenario
    data = extract_training_data(map_path, tracks)
    inputs = frame_inputs(data.frames, base.utility, chunk=CHUNK)
    result = train(map_path, tracks, base, proximity_grid=GRID, workers=1)
    return data, inputs, result


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as c:
        yield c


def assert_same_data(a, b):
    # Byte identity of one process vs two dask workers on this machine: the same code on the same CPU and
    # libraries gives the same bits whatever the process; across CPUs only tolerances hold.
    assert a.files == b.files and a.n_rows == b.n_rows and a.drop_counts == b.drop_counts
    assert len(a.cases) == len(b.cases) and len(a.frames) == len(b.frames) and len(a.segments) == len(b.segments)
    for f in fields(a.frames):
        x, y = getattr(a.frames, f.name), getattr(b.frames, f.name)
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f.name
    assert [(c.file, c.zone_id, c.target_id, c.interacting_id, c.label_pass) for c in a.cases] == \
        [(c.file, c.zone_id, c.target_id, c.interacting_id, c.label_pass) for c in b.cases]
    for s, t in zip(a.segments, b.segments, strict=True):
        assert (s.file, s.zone_id, s.role, s.track_id) == (t.file, t.zone_id, t.role, t.track_id)
        assert np.array_equal(s.s, t.s) and np.array_equal(s.v, t.v)


def assert_same_inputs(a, b):
    for f in fields(a):
        assert np.array_equal(getattr(a, f.name), getattr(b, f.name), equal_nan=True), f.name


def assert_same_training(a, b):
    assert_same_data(a.data, b.data)
    assert_same_inputs(a.inputs, b.inputs)
    assert a.ioc.n_demos == b.ioc.n_demos
    np.testing.assert_allclose(a.model.utility.theta, b.model.utility.theta, rtol=0, atol=1e-12)
    assert a.proximity_losses.keys() == b.proximity_losses.keys()
    np.testing.assert_allclose(list(a.proximity_losses.values()), list(b.proximity_losses.values()), rtol=0,
                               atol=1e-12)
    pa, pb = a.model.cpt, b.model.cpt
    for name in ("alpha", "beta", "lam", "gamma", "delta", "u0", "temperature"):
        assert getattr(pa, name) == pytest.approx(getattr(pb, name), rel=0, abs=1e-12), name
    assert pa.weighting == pb.weighting
    assert a.fit.loss == pytest.approx(b.fit.loss, rel=0, abs=1e-12)


def test_the_reference_scenario_exercises_every_step(serial):
    data, inputs, result = serial
    assert len(data.files) == 2 and len(data.cases) >= 20
    assert len(data.frames) > 3 * CHUNK  # several utility tasks
    assert {bool(x) for x in data.frames.label_pass} == {True, False}
    assert result.ioc is not None and result.ioc.n_demos >= 5
    assert set(result.proximity_losses) == set(GRID)
    assert np.all(np.isfinite(inputs.u_yield))


@pytest.mark.timeout(180)
def test_dask_cluster_gives_the_single_process_result(scenario, base, serial, cluster):
    map_path, tracks = scenario
    data0, inputs0, result0 = serial
    executor = make_executor(scheduler=cluster.scheduler_address)
    try:
        data = extract_training_data(map_path, tracks, executor=executor)
        inputs = frame_inputs(data.frames, base.utility, executor, chunk=CHUNK)
        # the tasks ran on the cluster's two worker processes, not here
        ran_on = executor.client.run(lambda: __import__("os").getpid())
        assert len(ran_on) == 2
    finally:
        executor.shutdown()
    assert executor.client.status == "closed"  # the executor owned its client and closed it
    assert_same_data(data0, data)
    assert_same_inputs(inputs0, inputs)
    assert_same_training(result0, train(map_path, tracks, base, proximity_grid=GRID,
                                        scheduler=cluster.scheduler_address))


@pytest.mark.timeout(180)
def test_local_process_pool_gives_the_single_process_result(scenario, base, serial):
    map_path, tracks = scenario
    data0, inputs0, result0 = serial
    executor = make_executor(workers=2)
    try:
        data = extract_training_data(map_path, tracks, executor=executor)
        inputs = frame_inputs(data.frames, base.utility, executor, chunk=CHUNK)
    finally:
        executor.shutdown()
    assert_same_data(data0, data)
    assert_same_inputs(inputs0, inputs)
    assert_same_training(result0, train(map_path, tracks, base, proximity_grid=GRID, workers=2))


def test_a_scheduler_address_without_a_cluster_fails_clearly():
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}), pytest.raises(OSError, match="127.0.0.1:9"):
        make_executor(scheduler="tcp://127.0.0.1:9")

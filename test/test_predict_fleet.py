"""``cpt-predictor predict`` over many recordings: one output per input, byte for byte the single-file run.

Three small synthetic recordings (``simulate --duration 20``, made once for the module) under
distinct names; the reference of each is ``predict`` on that file alone.  A Dask ``LocalCluster``
of two worker processes stands in for a fleet's cluster (``--scheduler ADDR``).
"""

from __future__ import annotations

import shutil

import pytest

from cpt_predictor.cli import main
from cpt_predictor.online.fleet import OUTPUT_SUFFIX, output_paths

SEEDS = (1, 2, 3)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """(map, [track files named rec<seed>.csv], {track file: its single-file predictions bytes})."""
    root = tmp_path_factory.mktemp("fleet")
    tracks = []
    for seed in SEEDS:
        d = root / f"sim{seed}"
        assert main(["simulate", "--out", str(d), "--seed", str(seed), "--duration", "20"]) == 0
        tracks.append(str(shutil.copy(d / "vehicle_tracks_000.csv", root / f"rec{seed}.csv")))
    map_path = str(root / f"sim{SEEDS[0]}" / "map.osm")  # the same map for every seed
    refs = {}
    for t in tracks:
        out = root / f"ref{len(refs)}.csv"
        assert main(["predict", "--map", map_path, "--tracks", t, "--out", str(out), "--workers", "1"]) == 0
        refs[t] = out.read_bytes()
    assert sum(r.count(b"\n") - 1 for r in refs.values()) > 50  # pairs to compare, not just headers
    return map_path, tracks, refs


def predict(map_path, tracks, out, *options):
    return main(["predict", "--map", map_path, "--tracks", *map(str, tracks), "--out", str(out), "--no-progress",
                 *options])


def outputs(out_dir):
    return {p.name: p.read_bytes() for p in sorted(out_dir.iterdir())}


def expected(refs):
    return {f"rec{s}{OUTPUT_SUFFIX}": refs[t] for s, t in zip(SEEDS, refs, strict=True)}


@pytest.mark.timeout(120)
def test_several_files_give_one_output_each_equal_to_the_single_file_run(recordings, tmp_path, capsys):
    map_path, tracks, refs = recordings
    assert predict(map_path, tracks, tmp_path / "pool", "--workers", "2") == 0  # a local pool, a file per task
    assert outputs(tmp_path / "pool") == expected(refs)
    assert predict(map_path, tracks, tmp_path / "here", "--workers", "1") == 0  # in this process, in order
    assert outputs(tmp_path / "here") == expected(refs)
    out = capsys.readouterr()
    assert "wrote 3 files" in out.out and all(t in out.err for t in tracks)


@pytest.mark.timeout(180)
def test_a_two_worker_dask_cluster_gives_the_one_process_outputs(recordings, tmp_path):
    distributed = pytest.importorskip("distributed", reason="the optional extra 'distributed' (requirements.txt)")
    map_path, tracks, refs = recordings
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as cluster:
        assert predict(map_path, tracks, tmp_path / "dask", "--scheduler", cluster.scheduler_address) == 0
        with distributed.Client(cluster.scheduler_address) as client:  # the tasks' scenes were loaded there
            loaded = client.run(lambda: len(__import__("cpt_predictor.online.fleet").online.fleet._SCENES))
    assert len(loaded) == 2 and sum(loaded.values()) >= 1
    assert outputs(tmp_path / "dask") == expected(refs)


@pytest.mark.timeout(120)
def test_a_corrupt_and_a_missing_file_are_named_and_the_others_written(recordings, tmp_path, capsys):
    map_path, tracks, refs = recordings
    corrupt = tmp_path / "corrupt.csv"
    corrupt.write_text("track_id,frame_id,timestamp_ms\n1,2,3\n")
    missing = tmp_path / "missing.csv"
    out = tmp_path / "out"
    assert predict(map_path, [tracks[0], corrupt, missing, *tracks[1:]], out, "--workers", "2") == 1
    assert outputs(out) == expected(refs)  # the good files, nothing for the bad ones
    err = capsys.readouterr().err
    assert f"{corrupt}: error: " in err and "header" in err
    assert f"{missing}: error: " in err and "No such file" in err
    assert f"2 of 5 files failed: {corrupt}, {missing}" in err


def test_an_output_with_other_contents_is_kept_unless_forced(recordings, tmp_path, capsys):
    map_path, tracks, refs = recordings
    out = tmp_path / "out"
    assert predict(map_path, tracks[:2], out, "--workers", "1") == 0
    assert predict(map_path, tracks[:2], out, "--workers", "1") == 0  # the same contents: left as they are
    assert "wrote 0 files" in capsys.readouterr().out
    edited = out / f"rec{SEEDS[0]}{OUTPUT_SUFFIX}"
    edited.write_bytes(b"mine\n")
    assert predict(map_path, tracks[:2], out, "--workers", "1") == 1
    assert edited.read_bytes() == b"mine\n" and "exists with other contents (--force" in capsys.readouterr().err
    assert predict(map_path, tracks[:2], out, "--workers", "1", "--force") == 0
    assert edited.read_bytes() == refs[tracks[0]]
    assert sorted(p.name for p in out.iterdir()) == sorted(expected(refs))[:2]  # no temporary file left


def test_one_file_into_a_directory_and_two_inputs_of_one_name(recordings, tmp_path, capsys):
    map_path, tracks, refs = recordings
    d = tmp_path / "d"
    assert predict(map_path, tracks[:1], f"{d}/", "--workers", "1") == 0  # --out ending in /: a directory
    assert outputs(d) == {f"rec{SEEDS[0]}{OUTPUT_SUFFIX}": refs[tracks[0]]}
    other = tmp_path / "elsewhere" / f"rec{SEEDS[0]}.csv"
    other.parent.mkdir()
    shutil.copy(tracks[0], other)
    assert predict(map_path, [tracks[0], other], tmp_path / "clash", "--workers", "1") == 1  # refused at once
    assert "would write the same output" in capsys.readouterr().err and not (tmp_path / "clash").exists()
    with pytest.raises(ValueError, match="rec1.predictions.csv"):
        output_paths(tmp_path, [tracks[0], str(other)])

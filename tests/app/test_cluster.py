"""Jobs on a Dask cluster (app.cluster): a LocalCluster of 2 worker processes gives the
local path's capture and vocabulary bit for bit; a lost worker's task is run again; a
cluster that goes away fails the job with a message that says so.

The cluster tests need the optional extra (pip install -e '.[cluster]') and skip without
it; ``.ci/run`` runs them (marker ``cluster``)."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from app.cluster import INSTALL_HINT, Cluster, ClusterError, ClusterSpec, parse_cluster

RESOLUTION = 64
"""Voxels along the capture volume's longest side in these tests (quick, frames still
carve and read)."""


def test_cluster_specs_parse_and_bad_ones_say_what_is_expected():
    assert parse_cluster("local:2") == ClusterSpec(None, 2)
    assert parse_cluster(" tcp://10.0.0.5:8786 ") == ClusterSpec("tcp://10.0.0.5:8786")
    assert str(parse_cluster("local:3")) == "local:3"
    with pytest.raises(ClusterError, match=r"local:N takes N worker processes, 1 to 256"):
        parse_cluster("local:0")
    with pytest.raises(ClusterError, match=r"neither local:N .* tcp://HOST:8786"):
        parse_cluster("10.0.0.5:8786")


def test_without_dask_a_cluster_asks_for_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails as if absent
    with pytest.raises(ClusterError) as e, Cluster("local:1"):
        pass
    assert str(e.value) == f"--cluster needs Dask, which is not installed; {INSTALL_HINT}"


def test_core_imports_no_dask():
    import subprocess

    code = ("import sys, core.capture.pipeline, core.vocab.derive, core.parallel, app.cli; "
            "print(any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[2],
                         env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])})
    assert out.stdout.strip() == "False"


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 worker processes (one thread each) for the module."""
    pytest.importorskip("distributed")
    with Cluster("local:2") as c:
        yield c


def _same_capture(a, b):
    assert np.array_equal(a.motion.values, b.motion.values)
    assert np.array_equal(a.positions, b.positions)
    assert a.status == b.status and np.array_equal(a.fitted, b.fitted)
    assert a.model.names == b.model.names


@pytest.mark.cluster
def test_capture_on_the_cluster_is_the_local_capture_bit_for_bit(cluster, tiny_session):
    from core.capture.pipeline import capture
    from core.capture.session import open_session

    here = capture(open_session(tiny_session), resolution=RESOLUTION, smooth_s=0.0)
    calls = []
    there = capture(open_session(tiny_session), resolution=RESOLUTION, smooth_s=0.0,
                    executor=cluster.executor, progress=lambda f, m: calls.append(f))
    _same_capture(here, there)
    assert calls == [0.25, 0.5, 0.75, 1.0]


@pytest.mark.cluster
def test_derivation_on_the_cluster_is_the_local_one_bit_for_bit(cluster, motion_09):
    from core.vocab.derive import derive
    from core.vocab.features import FK_BLOCK

    here = derive(motion_09).vocabulary
    ex = _Recording(cluster.executor)
    there = derive(motion_09, executor=ex).vocabulary
    # KCS's limb centroids in blocks of frames, a task each.
    assert ex.names.count("block_centroids") == -(-motion_09.n_frames // FK_BLOCK)
    assert np.array_equal(here.bounds, there.bounds)
    assert np.array_equal(here.embedding, there.embedding)
    assert np.array_equal(here.primitive_labels, there.primitive_labels)
    assert np.array_equal(here.behavior_labels, there.behavior_labels)


@pytest.mark.cluster
def test_capture_command_with_cluster_writes_the_local_motion(cluster, tiny_session,
                                                              tmp_path):
    from app.cli import main
    from core.io import load_motion

    args = ["capture", str(tiny_session), "--resolution", str(RESOLUTION)]
    assert main([*args, "-o", str(tmp_path / "here.npz")]) == 0
    assert main([*args, "-o", str(tmp_path / "there.npz"), "--cluster", cluster.address]) == 0
    assert np.array_equal(load_motion(tmp_path / "here.npz").values,
                          load_motion(tmp_path / "there.npz").values)


def _exit_once(marker: str) -> int:
    """Kill the worker running it the first time (a machine lost mid-task), else 42."""
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return 42


@pytest.mark.cluster
def test_a_shared_value_reaches_every_task_as_the_value(cluster):
    from core.parallel import run_all, share

    value = np.arange(1000.0)
    handle = share(cluster.executor, value)
    assert handle is not value  # sent once, a handle in its place
    assert run_all(cluster.executor, np.sum, [(handle,)] * 4) == [float(value.sum())] * 4


@pytest.mark.cluster
def test_a_task_whose_worker_is_lost_runs_again(cluster, tmp_path):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # tests are no package
    try:
        fut = cluster.executor.submit(_exit_once, str(tmp_path / "died"))
        assert fut.result(timeout=120) == 42
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert (tmp_path / "died").exists()  # it did die once


@pytest.mark.cluster
def test_a_job_whose_cluster_goes_away_fails_clearly_and_runs_again():
    pytest.importorskip("distributed")
    from core.parallel import run_all

    with pytest.raises(ClusterError) as e, Cluster("local:1") as c:
        threading.Timer(1.0, c._local.close).start()  # the scheduler goes mid-job
        run_all(c.executor, time.sleep, [(0.2,)] * 200)
    assert "went away during the job" in str(e.value)
    assert str(e.value).endswith("check that its scheduler and workers are running, then "
                                 "run the job again.")
    with Cluster("local:1") as c:  # and again, on a cluster that stays
        assert run_all(c.executor, abs, [(-3,), (4,)]) == [3, 4]


@pytest.mark.cluster
def test_an_unreachable_scheduler_fails_the_job_clearly(monkeypatch, tmp_path):
    pytest.importorskip("distributed")
    import app.cluster
    from app.services.tasks import run_job

    monkeypatch.setattr(app.cluster, "CONNECT_S", 1.0)

    class Box:
        def __init__(self):
            self.msgs = []

        def put(self, msg):
            self.msgs.append(msg)

    box = Box()
    run_job("derive", str(tmp_path), {}, box, background=False, cluster="tcp://127.0.0.1:9")
    kind, message = box.msgs[-1][:2]
    assert kind == "error"
    assert message.startswith("cannot reach the Dask scheduler at tcp://127.0.0.1:9")
    assert "--cluster local:N" in message


@pytest.mark.cluster
def test_capture_job_runs_on_the_cluster(cluster, tmp_path, tiny_session):
    from fastapi.testclient import TestClient

    from app.config import Settings
    from app.main import create_app
    from tests.app.conftest import BASE, zip_folder

    settings = Settings(sessions=tmp_path / "sessions", cluster=cluster.address)
    with TestClient(create_app(settings), base_url=BASE) as c:
        s = c.post("/api/sessions", files=[("files", ("t.zip", zip_folder(tiny_session)))]
                   ).json()
        job = c.post(f"/api/sessions/{s['id']}/capture",
                     json={"resolution": RESOLUTION}).json()["job_id"]
        done = c.app.state.jobs.wait(job, timeout=300)
    assert done["state"] == "done", done
    assert done["result"]["frames"] == 4


class _Recording:
    """An executor that runs on ``inner`` and records the functions submitted."""

    def __init__(self, inner):
        self.inner = inner
        self.names = []
        self.shared = 0

    def submit(self, fn, *args):
        self.names.append(fn.__name__)
        return self.inner.submit(fn, *args)

    def share(self, value):
        self.shared += 1
        return self.inner.share(value)


@pytest.mark.cluster
def test_collection_on_the_cluster_is_the_local_one_bit_for_bit_file_by_file(
        cluster, motion_01, motion_09):
    from core.vocab.collection import derive_collection
    from core.vocab.distance import DISTANCE_BLOCKS
    from core.vocab.features import FK_BLOCK

    names = ["86_01", "86_09"]
    here = derive_collection([motion_01, motion_09], names=names)
    ex = _Recording(cluster.executor)
    there = derive_collection([motion_01, motion_09], names=names, executor=ex)
    # Each file's features and windowed behaviours are a task of their own; so is each
    # block of frames of KCS's limb centroids, and each block of segment distances, whose
    # exemplars went to the workers once.
    assert ex.names.count("_file_features") == 2
    assert ex.names.count("block_centroids") == sum(
        -(-m.n_frames // FK_BLOCK) for m in (motion_01, motion_09))
    assert ex.names.count("_file_window_behaviors") == 2
    assert ex.names.count("_block_distances") == DISTANCE_BLOCKS and ex.shared == 1
    a, b = here.vocabulary, there.vocabulary
    assert here.segmentation.method == there.segmentation.method
    for field in ("bounds", "embedding", "primitive_labels", "behavior_labels",
                  "frame_behaviors", "behavior_embedding"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert a.files == b.files


@pytest.mark.cluster
def test_a_file_that_cannot_be_segmented_on_the_cluster_is_named(cluster, motion_01):
    from core.errors import DataError
    from core.vocab.collection import derive_collection

    with pytest.raises(DataError, match=r"^short: the motion has 20 frames .* segmentation "
                                        r"needs at least"):
        derive_collection([motion_01, motion_01.frames(0, 20)], names=["86_01", "short"],
                          executor=cluster.executor)


@pytest.mark.cluster
def test_a_scheduler_without_workers_fails_the_job_clearly(monkeypatch, tmp_path):
    distributed = pytest.importorskip("distributed")
    import app.cluster
    from app.services.tasks import run_job

    monkeypatch.setattr(app.cluster, "WORKERS_S", 1.0)
    with distributed.LocalCluster(n_workers=0, dashboard_address=":0") as empty:
        box = _Box()
        t = time.monotonic()
        run_job("derive", str(tmp_path), {}, box, background=False,
                cluster=empty.scheduler_address)
        assert time.monotonic() - t < 30
    kind, message = box.msgs[-1][:2]
    assert kind == "error"
    assert message == (f"the Dask scheduler at {empty.scheduler_address} has no workers "
                       f"(none joined in 1 s); start some (dask worker "
                       f"{empty.scheduler_address}), or use --cluster local:N.")


class _Box:
    def __init__(self):
        self.msgs = []

    def put(self, msg):
        self.msgs.append(msg)


@pytest.mark.cluster
def test_a_cluster_job_reports_tasks_done_of_total(cluster, tmp_path, tiny_session):
    import shutil

    from app.services.tasks import run_job

    shutil.copytree(tiny_session, tmp_path / "capture")
    (tmp_path / "inputs").mkdir()
    (tmp_path / "capture_out").mkdir()
    box = _Box()
    run_job("capture", str(tmp_path), {"resolution": RESOLUTION}, box, background=False,
            cluster=cluster.address)
    assert box.msgs[-1][0] == "done", box.msgs[-1]
    counts = [m[2].rsplit(": ", 1)[1] for m in box.msgs
              if m[0] == "progress" and m[2].endswith(" tasks")]
    assert counts == ["1/4 tasks", "2/4 tasks", "3/4 tasks", "4/4 tasks"]

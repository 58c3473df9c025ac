"""The executor: local processes and Ray give the same results; files reach Ray workers through the
object store; bad back ends are refused; Ctrl-C cancels remote tasks."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from iosg_cli.errors import IosgError
from iosg_cli.evaluation.runner import without_timings
from iosg_cli.parallel.executor import LOCAL_RAY_SYSTEM, ExecutorConfig, LocalExecutor, RayExecutor, make_executor
from iosg_cli.parallel.shipping import FileView, Shipment, installed_roots, unpack

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.objects import box_folder  # noqa: E402

COLOURS = ("0.9 0.2 0.1 1", "0.1 0.3 0.9 1", "0.2 0.8 0.2 1")


def iosg(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, cwd=cwd)


# ---------------------------------------------------------------------------------------------- shipping

def test_shipment_carries_files_under_their_relative_layout_and_rebases_installed_ones(tmp_path, monkeypatch):
    monkeypatch.setenv("IOSG_SHIPMENT_CACHE", str(tmp_path / "cache"))
    scenes = tmp_path / "project" / "scenes"
    objects = tmp_path / "project" / "objects" / "box"
    scenes.mkdir(parents=True)
    objects.mkdir(parents=True)
    (scenes / "a.yaml").write_text("urdf: ../objects/box/model.urdf\n")
    (objects / "model.urdf").write_text("<robot/>")
    (objects / "mesh.obj").write_bytes(b"v 0 0 0\n")
    pybullet_plane = installed_roots()["pybullet_data"] / "plane.urdf"
    shipment = Shipment.pack([scenes / "a.yaml", objects, pybullet_plane])
    assert shipment.files == 3                                   # pybullet_data is every node's own
    assert Shipment.pack([objects, scenes / "a.yaml"]).digest == shipment.digest   # order does not matter
    view = FileView(shipment)
    local = Path(view.path(scenes / "a.yaml"))
    assert local != scenes / "a.yaml" and local.read_text() == "urdf: ../objects/box/model.urdf\n"
    assert (local.parent / "../objects/box/mesh.obj").resolve().read_bytes() == b"v 0 0 0\n"   # relative refs hold
    assert view.path(pybullet_plane) == str(pybullet_plane)      # rebased onto this node's installation
    assert view.path("zoo:tsn-default") == "zoo:tsn-default" and view.path(None) is None
    assert unpack(shipment) == local.parents[1]                  # unpacked once per archive
    assert FileView().path(scenes / "a.yaml") == str(scenes / "a.yaml")   # the local back end reads in place


def test_shipment_of_a_missing_file_names_it(tmp_path):
    with pytest.raises(IosgError) as err:
        Shipment.pack([tmp_path / "gone.urdf"])
    assert "gone.urdf" in str(err.value)


def test_executor_config_refuses_bad_choices():
    with pytest.raises(IosgError, match="unknown back end 'dask'"):
        ExecutorConfig("dask").validate()
    with pytest.raises(IosgError, match="--ray-address needs the Ray back end"):
        ExecutorConfig("local", 2, "auto").validate()


def test_a_ray_address_where_nothing_listens_fails_within_seconds(tmp_path):
    import socket

    with socket.socket() as sock:              # a port on this machine where nothing listens
        sock.bind(("127.0.0.1", 0))
        address = f"127.0.0.1:{sock.getsockname()[1]}"
    started = time.monotonic()
    with pytest.raises(IosgError) as err:
        ExecutorConfig("ray", 2, address).validate()
    assert time.monotonic() - started < 5
    assert err.value.source == "--ray-address" and f"no Ray cluster answers at {address}" in err.value.message
    assert "ray start --head" in err.value.fix and "leave --ray-address out" in err.value.fix
    with pytest.raises(IosgError, match="'headnode' is not HOST:PORT"):
        ExecutorConfig("ray", 1, "headnode").validate()
    stderr = _eval_refuses_the_address(address, tmp_path)
    assert f"--ray-address: no Ray cluster answers at {address}" in stderr and "ray start --head" in stderr


def _eval_refuses_the_address(address: str, tmp_path) -> str:
    """``iosg eval --backend ray --ray-address ADDRESS`` fails within seconds, cleanly, writing nothing; its
    stderr."""
    out = tmp_path / "r.json"
    started = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "iosg_cli", "eval", "coordination-01", "--policy", "random", "--trials",
                        "1", "--backend", "ray", "--ray-address", address, "--out", str(out)],
                       capture_output=True, text=True, timeout=90)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and not out.exists()
    assert time.monotonic() - started < 30                 # interpreter start and importing Ray included
    return r.stderr


def test_a_ray_address_where_something_else_listens_fails_within_seconds(tmp_path):
    import socket
    import threading

    def answer_http(listener):                 # a web server on the port, say, instead of Ray's GCS
        while True:
            try:
                conn, _ = listener.accept()
            except OSError:
                return
            with conn:
                conn.recv(64)
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")

    with socket.socket() as silent, socket.socket() as web:
        for sock in (silent, web):
            sock.bind(("127.0.0.1", 0))
            sock.listen(4)
        threading.Thread(target=answer_http, args=(web,), daemon=True).start()
        for sock, said in ((silent, "no answer within 2 s"), (web, "it answered b'HTTP/1.1 '")):
            address = f"127.0.0.1:{sock.getsockname()[1]}"
            started = time.monotonic()
            with pytest.raises(IosgError) as err:
                ExecutorConfig("ray", 2, address).validate()
            assert time.monotonic() - started < 5
            assert err.value.source == "--ray-address"
            assert f"what listens at {address} is not a Ray cluster: it does not speak gRPC ({said})" in \
                err.value.message
            assert "'ray start --head' prints it" in err.value.fix and "leave --ray-address out" in err.value.fix
        address = f"127.0.0.1:{silent.getsockname()[1]}"
        stderr = _eval_refuses_the_address(address, tmp_path)
    assert f"--ray-address: what listens at {address} is not a Ray cluster" in stderr and "fix:" in stderr


def test_a_ray_address_of_a_real_cluster_passes_the_probe(monkeypatch):
    import socket

    import ray

    from iosg_cli.parallel.executor import probe_ray_address

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        port = ray.get_runtime_context().gcs_address.rsplit(":", 1)[1]
        probe_ray_address(f"127.0.0.1:{port}")          # Ray's GCS answers the HTTP/2 preface: no error
    finally:
        ray.shutdown()
    monkeypatch.setenv("RAY_USE_TLS", "1")              # a TLS cluster answers TLS only: accepting is enough
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        probe_ray_address(f"127.0.0.1:{silent.getsockname()[1]}")


def test_eval_with_an_unknown_backend_fails_clearly_and_writes_nothing(tmp_path):
    out = tmp_path / "r.json"
    r = iosg("eval", "coordination-01", "--backend", "dask", "--trials", "1", "--out", str(out))
    assert r.returncode != 0 and "unknown back end 'dask'" in r.stdout + r.stderr and "local, ray" in r.stdout + r.stderr
    assert not out.exists()
    r = iosg("gen-data", "--out", str(tmp_path / "d"), "--backend", "local", "--ray-address", "auto", "--limit", "1")
    assert r.returncode != 0 and "--backend ray" in r.stdout + r.stderr
    assert not (tmp_path / "d").exists()


def _square(job, view):
    return job * job


def test_local_executor_keeps_job_order_and_reports_each_job():
    seen = []
    with LocalExecutor(2) as pool:
        assert pool.map(_square, list(range(6)), progress=lambda k, r: seen.append((k, r))) == [k * k for k in range(6)]
    assert seen == [(k, k * k) for k in range(6)]


def _die_once(job, view):
    """The first attempt at job 1 kills its worker process, as an out-of-memory kill would."""
    k, folder = job
    marker = Path(folder) / f"died-{k}"
    if k == 1 and not marker.exists():
        marker.write_text("")
        os._exit(9)
    return k * 10


def test_a_killed_local_worker_is_replaced_and_its_jobs_run_again(tmp_path):
    with LocalExecutor(2) as pool:
        assert pool.map(_die_once, [(k, str(tmp_path)) for k in range(4)]) == [0, 10, 20, 30]
    assert (tmp_path / "died-1").exists()


# ---------------------------------------------------------------------------------------------- Ray

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def ray_instance():
    """A local Ray instance with 2 CPUs and no dashboard, shared by this module's tests."""
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False,
             _system_config=LOCAL_RAY_SYSTEM)
    yield
    ray.shutdown()


def _custom_scene(tmp_path: Path) -> Path:
    """A scene outside the repository whose target is a URDF beside it: it has to travel to the workers."""
    box_folder(tmp_path / "objects", [(0.04, 0.04, 0.04)], COLOURS, mass=0.1)
    scene = tmp_path / "scenes" / "box-scene.yaml"
    scene.parent.mkdir(parents=True)
    scene.write_text("""version: 1
name: custom-box
task: coordination
objects:
- name: target
  urdf: ../objects/000_box/model.urdf
  position: [0.5, 0.0, 0.02]
  target: true
- name: block
  shape: cube
  size: [0.04, 0.04, 0.04]
  color: blue
  position: [0.5, 0.06, 0.02]
""")
    return scene




def test_ray_eval_matches_the_local_run_trial_for_trial(ray_instance, tmp_path):
    from iosg_cli.evaluation.runner import EvalConfig, run_evaluation
    from iosg_cli.scene.shipped import resolve_shipped

    files = [resolve_shipped("coordination")[0], _custom_scene(tmp_path)]
    local = run_evaluation(files, EvalConfig(trials=2, seed=3, workers=1, max_motions=3))
    seen = []
    remote = run_evaluation(files, EvalConfig(trials=2, seed=3, workers=2, backend="ray", max_motions=3),
                            progress=seen.append)
    assert len(seen) == 4
    assert without_timings(remote) == without_timings(local)
    assert [r.file for r in remote] == [str(f) for f in files for _ in range(2)]    # the driver's names
    assert any(r.success for r in local if r.scene == "custom-box")             # the shipped URDF was loaded


def test_ray_gen_data_writes_the_same_files_as_local(ray_instance, tmp_path):
    from iosg_cli.data.catalog import builtin_catalog, user_catalog
    from iosg_cli.data.gendata import GenDataConfig, generate

    folder = box_folder(tmp_path / "boxes", [(0.04, 0.05, 0.03), (0.06, 0.03, 0.03), (0.05, 0.05, 0.05)], COLOURS,
                        mass=0.1)
    catalog = builtin_catalog(2, 0, 0)[:2] + user_catalog(folder, "mine")
    cfg = GenDataConfig(views_per_object=2, refs_per_object=1, distractors=1)
    local = generate(tmp_path / "local", catalog, cfg, workers=1)
    seen = []
    remote = generate(tmp_path / "ray", catalog, cfg, progress=seen.append,
                      executor=ExecutorConfig("ray", 2))
    assert len(seen) == len(catalog)
    assert local["objects"] == remote["objects"]
    for entry in local["objects"]:
        assert entry["views"] == 2, entry
        a, b = (np.load(tmp_path / run / entry["file"]) for run in ("local", "ray"))
        for key in a.files:
            assert np.array_equal(a[key], b[key]), (entry["id"], key)
    # a rerun finds every file up to date and renders nothing
    again = []
    generate(tmp_path / "ray", catalog, cfg, progress=again.append, executor=ExecutorConfig("ray", 2))
    assert json.loads((tmp_path / "ray" / "index.json").read_text())["objects"] == remote["objects"]


def _slow(job, view):
    k, folder = job
    time.sleep(0.5 if k == 0 else 3.0)
    (Path(folder) / f"{k}.done").write_text("done")
    return k


def _refuse(job, view):
    raise IosgError(f"job {job} refused", source="a worker", fix="nothing")


@pytest.fixture
def by_value():
    """This module's job functions travel to Ray workers by value (tests/ is not importable there)."""
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def test_an_interrupted_ray_map_cancels_the_remote_tasks(ray_instance, by_value, tmp_path):
    def stop(k, result):
        raise KeyboardInterrupt

    executor = RayExecutor(2)
    assert not executor.started                                   # joined the running instance: left running
    with pytest.raises(KeyboardInterrupt):
        executor.map(_slow, [(k, str(tmp_path)) for k in range(3)], progress=stop)
    time.sleep(4.0)
    assert sorted(p.name for p in tmp_path.glob("*.done")) == ["0.done"]   # the others never finished
    executor.close()
    assert ray.is_initialized()


def test_a_failing_remote_job_raises_its_own_error(ray_instance, by_value):
    with make_executor(ExecutorConfig("ray", 2)) as pool:
        assert pool.backend == "ray"
        with pytest.raises(IosgError, match="job 1 refused"):
            pool.map(_refuse, [1, 2])


def test_a_killed_ray_worker_is_replaced_and_its_job_runs_again(ray_instance, by_value, tmp_path):
    with RayExecutor(2) as pool:
        assert pool.map(_die_once, [(k, str(tmp_path)) for k in range(3)]) == [0, 10, 20]
    assert (tmp_path / "died-1").exists()


def test_record_with_a_joined_cluster_is_refused_before_any_trial(tmp_path):
    from iosg_cli.evaluation.runner import EvalConfig, run_evaluation
    from iosg_cli.scene.shipped import resolve_shipped

    with pytest.raises(IosgError, match="on their own nodes"):
        run_evaluation(resolve_shipped("coordination")[:1],
                       EvalConfig(trials=1, backend="ray", ray_address="auto", record_dir=str(tmp_path / "rec")))
    assert not (tmp_path / "rec").exists()


def test_gen_data_cli_on_ray_starts_and_stops_its_own_instance(tmp_path):
    r = iosg("gen-data", "--out", str(tmp_path / "d"), "--limit", "2", "--views", "1", "--refs", "1",
             "--backend", "ray", "--workers", "2")
    assert r.returncode == 0, r.stderr
    index = json.loads((tmp_path / "d" / "index.json").read_text())
    assert len(index["objects"]) == 2 and all(e["views"] == 1 for e in index["objects"])
    assert sorted(p.name for p in (tmp_path / "d" / "objects").iterdir()) == sorted(
        Path(e["file"]).name for e in index["objects"])                # written whole, nothing left over


def _transition(k: int) -> dict:
    state = np.full((5, 8, 8), float(k), np.float32)
    return {"state": state, "next_state": state + 1, "action": np.array([k % 2, 0, k % 8, 3]),
            "reward": 0.5 * (k % 3), "done": k % 4 == 0}


def test_the_replay_actor_grows_and_samples_as_the_local_buffer_does(ray_instance, tmp_path):
    from iosg_cli.train.replay import PrioritizedReplay
    from iosg_cli.train.replay_actor import RemoteReplay

    local, remote = PrioritizedReplay(16), RemoteReplay(PrioritizedReplay(16))
    try:
        remote.stage((1, 0), [(_transition(k), 0.1 * k) for k in range(3)])     # staged by an actor
        remote.stage((0, 0), [(_transition(9), None)])
        remote.stage((7, 0), [(_transition(5), 2.0)])                          # never taken: dropped
        for key in ((0, 0), (1, 0)):                                           # committed in the learner's order
            remote.commit(key)
        remote.drop_staged()
        for k, p in [(9, None)] + [(k, 0.1 * k) for k in range(3)]:
            local.add(_transition(k), p)
        assert len(remote) == len(local) == 4
        a, b = np.random.default_rng(5), np.random.default_rng(5)
        for _ in range(3):
            i_l, batch_l, w_l = local.sample(2, a)
            i_r, batch_r, w_r = remote.sample(2, b)                            # with the learner's generator
            assert np.array_equal(i_l, i_r) and np.array_equal(w_l, w_r)
            assert all(np.array_equal(x["state"], y["state"]) for x, y in zip(batch_l, batch_r))
            local.update_priorities(i_l, [0.3, 0.7])
            remote.update_priorities(i_r, [0.3, 0.7])
        assert a.random() == b.random()                                        # the generator moved alike
        remote.save(tmp_path / "replay.npz")
        back = PrioritizedReplay.load(tmp_path / "replay.npz")
        assert np.array_equal(back._priorities[:4], local._priorities[:4])
        with pytest.raises(KeyError):
            remote.commit((7, 0))                                              # dropped for good
    finally:
        remote.close()

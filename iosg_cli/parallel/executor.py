"""One small executor for the parallel parts (eval trials, gen-data objects): local processes or Ray.

``Executor.map(fn, jobs, files, progress)`` calls ``fn(job, view)`` for every job and returns the
results in job order, whatever the back end and the worker count; ``progress(k, result)`` hears of
each job as it ends (local: in job order; Ray: as they finish). ``view`` (a ``FileView``) says where the
driver's files lie on the worker: the local back end reads them in place; the Ray back end sends
``files`` once through the object store, so workers on other nodes need no shared disk. A job's
result must depend on the job alone (its seed comes from the run seed and the job's identity), so
both back ends give the same results.

Interruption: an exception in the driver (Ctrl-C, SIGTERM turned into an exception) stops the
workers (local processes are terminated, Ray tasks cancelled) before it reaches the caller.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Callable, Sequence

from iosg_cli.errors import IosgError
from iosg_cli.parallel.shipping import FileView, Shipment

BACKENDS = ("local", "ray")
LOCAL_RAY_SYSTEM = {"worker_niceness": 0}     # a Ray instance started here: workers at normal priority
PROBE_SECONDS = 2.0                           # how long --ray-address HOST:PORT may take to accept a connection
HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes(3) + b"\x04" + bytes(5)   # + an empty SETTINGS frame


@dataclass(frozen=True)
class ExecutorConfig:
    backend: str = "local"            # local (processes on this machine) | ray
    workers: int = 1                  # parallel jobs at a time
    ray_address: str | None = None    # Ray only; None: start a local instance; 'auto': join a running cluster

    def validate(self) -> "ExecutorConfig":
        if self.backend not in BACKENDS:
            raise IosgError(f"unknown back end {self.backend!r}", source="--backend",
                            fix=f"use one of: {', '.join(BACKENDS)}")
        if self.workers < 1:
            raise IosgError(f"--workers must be at least 1, got {self.workers}", source="--workers", fix="use 1 or more")
        if self.ray_address and self.backend != "ray":
            raise IosgError("--ray-address needs the Ray back end", source="--ray-address", fix="add --backend ray")
        if self.backend == "ray":
            import_ray()
            if self.ray_address not in (None, "", "local", "auto"):
                probe_ray_address(self.ray_address)
        return self


def _host_port(address: str) -> tuple[str, int]:
    """(host, port) of 'HOST:PORT', '[IPv6]:PORT' or 'ray://HOST:PORT'; anything else is an IosgError."""
    host, sep, port = address.split("://", 1)[-1].rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise IosgError(f"{address!r} is not HOST:PORT", source="--ray-address",
                        fix="give the head node's address as 'ray start --head' prints it (e.g. 10.0.0.5:6379), "
                            "'auto' for the cluster started on this machine, or leave --ray-address out")
    return host, int(port)


def probe_ray_address(address: str, timeout: float = PROBE_SECONDS) -> None:
    """Refuse a Ray address where nothing accepts a TCP connection within ``timeout`` seconds, or where what
    answers does not speak gRPC (HTTP/2: Ray's GCS and client server answer the connection preface with a SETTINGS
    frame); Ray itself would retry for minutes."""
    import socket

    host, port = _host_port(address)
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc) or type(exc).__name__)
        raise IosgError(f"no Ray cluster answers at {address} ({reason})", source="--ray-address",
                        fix="start the cluster there with 'ray start --head' (and 'ray start --address HEAD:6379' on "
                            "the other nodes), or leave --ray-address out for a local instance") from None
    if os.environ.get("RAY_USE_TLS", "").lower() in ("1", "true"):
        sock.close()                                      # a TLS cluster answers TLS only: the connection will do
        return
    head, said = b"", f"no answer within {timeout:g} s"
    with sock:
        try:
            sock.settimeout(timeout)
            sock.sendall(HTTP2_PREFACE)
            while len(head) < 9:
                chunk = sock.recv(9 - len(head))
                if not chunk:
                    said = "it closed the connection"
                    break
                head += chunk
        except OSError as exc:                            # no answer in time, or the connection reset
            if not isinstance(exc, TimeoutError):
                said = "it closed the connection"
    if len(head) < 9 or head[3] != 0x04:                 # the frame type of SETTINGS
        said = f"it answered {head!r}" if head else said
        raise IosgError(f"what listens at {address} is not a Ray cluster: it does not speak gRPC ({said})",
                        source="--ray-address",
                        fix="give the port of the head node's GCS, as 'ray start --head' prints it (6379 by default; "
                            "ray://HOST:10001 for a Ray client server), or leave --ray-address out for a local "
                            "instance")


def _exit_when_orphaned(parent: int, interval: float = 0.25) -> None:
    while True:
        time.sleep(interval)
        if os.getppid() != parent:
            os._exit(1)


def worker_init(parent: int, threads: int = 1) -> None:
    """Local workers leave SIGINT to their parent (which stops them) and exit if the parent disappears.

    Each worker's math libraries (torch, OpenMP) get ``threads`` threads, the cores shared out
    between the workers: oversubscribed threads make a learned policy many times slower.
    """
    from iosg_cli.sim.client import mute_native_stdout

    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = str(threads)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True, name="orphan-watch").start()
    mute_native_stdout()


def stop_processes(pool: ProcessPoolExecutor, grace: float = 2.0) -> None:
    """Terminate the pool's worker processes now (a running job is abandoned)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    deadline = time.monotonic() + grace
    for proc in processes:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)


class Executor:
    """``map(fn, jobs, files, progress)``: ``fn(job, view)`` per job, results in job order, ``progress(k,
    result)`` as job ``k`` ends; ``close`` (or leave the ``with`` block) when done."""

    backend = ""
    workers = 1

    def map(self, fn: Callable, jobs: Sequence, files=(), progress: Callable | None = None) -> list:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _local_call(fn, job):
    return fn(job, FileView())


class LocalExecutor(Executor):
    """Jobs in this process (1 worker) or in spawned processes on this machine.

    A worker process that dies (killed, out of memory) takes its pool down: the pool is started again
    and the unfinished jobs run again (their results depend on the job alone), at most ``restarts`` times.
    """

    backend = "local"

    def __init__(self, workers: int = 1, restarts: int = 3):
        self.workers = workers
        self.restarts = restarts
        self._processes: ProcessPoolExecutor | None = None    # kept from one map to the next until close

    def map(self, fn: Callable, jobs: Sequence, files=(), progress: Callable | None = None) -> list:
        if self.workers <= 1:
            results = []
            for k, job in enumerate(jobs):
                results.append(_local_call(fn, job))
                if progress:
                    progress(k, results[-1])
            return results
        from concurrent.futures.process import BrokenProcessPool

        results: dict[int, object] = {}
        deaths = 0
        while len(results) < len(jobs):
            try:                                     # a worker that died between maps breaks submit too
                pool = self._pool()
                futures = {k: pool.submit(_local_call, fn, jobs[k]) for k in range(len(jobs)) if k not in results}
                for k, future in futures.items():   # in job order; not map: it cancels futures the pool then
                    results[k] = future.result()     # fails to mark broken
                    if progress:
                        progress(k, results[k])
            except BrokenProcessPool:
                self._drop()
                deaths += 1
                if deaths > self.restarts:
                    raise IosgError(f"worker processes died {deaths} times", source="--workers",
                                    fix="check memory (each worker runs a simulator), or use fewer workers") from None
            except BaseException:
                self._drop()
                raise
        return [results[k] for k in range(len(jobs))]

    def _pool(self) -> ProcessPoolExecutor:
        import multiprocessing as mp

        if self._processes is None:
            threads = max(1, (os.cpu_count() or 1) // self.workers)
            self._processes = ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"),
                                                  initializer=worker_init, initargs=(os.getpid(), threads))
        return self._processes

    def _drop(self) -> None:
        """Stop the worker processes now (a running job is abandoned)."""
        if self._processes is not None:
            stop_processes(self._processes)
            self._processes.shutdown(wait=True)
            self._processes = None

    def close(self) -> None:
        if self._processes is not None:
            self._processes.shutdown(wait=True)
            self._processes = None


def _ray_call(fn, job, shipment: Shipment):
    from iosg_cli.sim.client import mute_native_stdout

    mute_native_stdout()
    return fn(job, FileView(shipment))


def import_ray():
    try:
        import ray
    except ImportError:
        raise IosgError("the Ray back end needs Ray, which is not installed", source="--backend ray",
                        fix="pip install 'iosg[ray]' (on every node of the cluster)") from None
    return ray


class RayExecutor(Executor):
    """Jobs as Ray tasks (one CPU each), at most ``workers`` at a time; files through the object store.

    ``address`` None starts a local Ray instance with ``workers`` CPUs (shut down on ``close``);
    'auto' or 'HOST:PORT' joins a running cluster (left running).
    """

    backend = "ray"

    def __init__(self, workers: int = 1, address: str | None = None):
        ray = import_ray()
        self.workers = workers
        self.started = False
        self._shipments: dict = {}     # the files' object-store copy, put once for every map that sends them
        if not ray.is_initialized():
            quiet = {"logging_level": "ERROR", "log_to_driver": False}
            try:
                if address in (None, "", "local"):
                    # Ray runs its workers at nice 15 by default; on one machine shared with other work that
                    # starves them, and local processes run at normal priority: so do these
                    ray.init(num_cpus=workers, include_dashboard=False, _system_config=LOCAL_RAY_SYSTEM, **quiet)
                else:
                    ray.init(address=address, **quiet)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise IosgError(f"cannot reach the Ray cluster ({exc})".splitlines()[0], source=f"--ray-address {address}",
                                fix="start it with 'ray start --head' (and 'ray start --address HEAD:6379' on the "
                                    "other nodes), or leave --ray-address out for a local instance") from None
            self.started = True

    def map(self, fn: Callable, jobs: Sequence, files=(), progress: Callable | None = None) -> list:
        import ray

        key = tuple(str(f) for f in files)
        if key not in self._shipments:               # train-dqn's actors send the same files every round
            self._shipments[key] = ray.put(Shipment.pack(files))
        shipment = self._shipments[key]
        task = ray.remote(num_cpus=1, max_retries=3)(_ray_call)   # retried only when a worker process dies
        results: list = [None] * len(jobs)
        pending: dict = {}
        queued = 0
        try:
            while queued < len(jobs) or pending:
                while queued < len(jobs) and len(pending) < self.workers:
                    pending[task.remote(fn, jobs[queued], shipment)] = queued
                    queued += 1
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    k = pending.pop(ref)
                    results[k] = _get(ray, ref)
                    if progress:
                        progress(k, results[k])
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        return results

    def close(self) -> None:
        self._shipments.clear()
        if self.started:
            import ray

            ray.shutdown()
            self.started = False


def _get(ray, ref):
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, Exception):
            raise cause from None
        raise


def make_executor(cfg: ExecutorConfig) -> "Executor":
    """The executor for ``cfg``; use it as a context manager (or call ``close``)."""
    cfg.validate()
    if cfg.backend == "ray":
        return RayExecutor(cfg.workers, cfg.ray_address)
    return LocalExecutor(cfg.workers)

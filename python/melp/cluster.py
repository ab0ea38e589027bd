"""A pool of Ray actors that each build a runner once and run jobs on it.

    from melp.cluster import WorkerPool

    pool = WorkerPool(make_runner, (config,), address="", workers=2)  # each: make_runner(config)
    results = pool.map("run", [(job0,), (job1,)])   # job k on actor k, results in job order
    pool.retries                                     # jobs re-run after an actor died
    pool.close()                                     # kills the actors, disconnects

Training (``melp.train.backend``) runs an iteration's episodes on it; an
evaluation can run its trials the same way with its own runner.

Rules that matter:

* ``ray`` is an optional extra: without it :func:`require_ray` raises a
  :class:`ClusterError` that says how to install it.
* ``address=""`` starts a local Ray instance with this machine's cores (or
  joins the one this process already started); any other address joins that
  cluster. An unreachable cluster, or one with no CPU, is a
  :class:`ClusterError` naming the address.
* Each actor calls ``factory(*args)`` once and keeps the runner; ``map``
  sends job ``k`` to actor ``k mod workers``. An actor that dies is replaced
  by a fresh one and its job re-run there (at most ``MAX_RETRIES`` times per
  job); results come back in job order, so they do not depend on which
  actor ran what, or on retries, as long as the runner is a pure function of
  its jobs.
* ``workers=0`` means one actor per CPU of the cluster, at most ``most``.
* Actors ask for ``min(1, CPUs / workers)`` CPUs each, so any worker count
  fits a cluster; runners should use one simulation thread each.
"""

from __future__ import annotations

import os
import signal
import socket
from collections.abc import Callable, Sequence
from typing import Any

INSTALL_HINT = 'the ray backend needs Ray: pip install -e ".[ray]"  (or: pip install "ray>=2.9")'
CONNECT_TIMEOUT_S = 10.0
"""How long a cluster address may take to accept a connection."""
MAX_RETRIES = 3
"""Times one job is re-run on a replacement actor before the pool gives up."""


class ClusterError(ValueError):
    """Ray is missing, the cluster cannot be reached or has no CPU to run on, or
    its actors keep dying."""


def require_ray():
    """The ``ray`` module, or a :class:`ClusterError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ClusterError(INSTALL_HINT) from None
    return ray


def _check_reachable(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """A :class:`ClusterError` unless ``host:port`` (or ``ray://host:port``)
    accepts a TCP connection: Ray itself retries an unreachable address forever."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return  # "", "auto", "local": Ray resolves them (and fails fast)
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as error:
        raise ClusterError(f"cannot reach the Ray cluster at {address}: {error}") from None


class _Actor:
    """The body of every Ray actor: one runner, built once."""

    def __init__(self, factory: Callable[..., Any], args: tuple):
        self.runner = factory(*args)

    def call(self, method: str, args: tuple, die: bool = False) -> Any:
        result = getattr(self.runner, method)(*args)
        if die:  # test hook: the process dies after its work, before it answers
            os.kill(os.getpid(), signal.SIGKILL)
        return result

    def pid(self) -> int:
        return os.getpid()


class WorkerPool:
    """``workers`` Ray actors, each holding ``factory(*args)``."""

    def __init__(self, factory: Callable[..., Any], args: tuple = (), address: str = "",
                 workers: int = 0, most: int | None = None):  # fmt: skip
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise ValueError(f"workers must be an integer >= 0, got {workers!r}")
        ray = self._ray = require_ray()
        where = address or "a local Ray instance"
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            _check_reachable(address)
            try:
                ray.init(address=address or None, include_dashboard=False,
                         logging_level="ERROR", log_to_driver=False)  # fmt: skip
            except Exception as error:  # Ray raises ConnectionError, RuntimeError, ...
                first = str(error).strip().splitlines()[0] if str(error).strip() else ""
                raise ClusterError(f"cannot reach the Ray cluster at {where}: "
                                   f"{type(error).__name__}: {first}") from None  # fmt: skip
        cpus = float(ray.cluster_resources().get("CPU", 0.0))
        if cpus <= 0:
            self.close()
            raise ClusterError(f"the Ray cluster at {where} has no workers (no CPU)")
        self.workers = max(1, min(workers or int(cpus), most or workers or int(cpus)))
        self.address = where
        self._remote = ray.remote(num_cpus=min(1.0, cpus / self.workers))(_Actor)
        self._factory, self._args = factory, args
        self._actors = [self._spawn() for _ in range(self.workers)]
        self.retries = 0
        self.die_once: int | None = None
        """Test hook: the actor that runs job ``die_once`` of the next ``map`` dies."""

    def _spawn(self):
        return self._remote.remote(self._factory, self._args)

    def pids(self) -> list[int]:
        """The process ids of the actors, in actor order."""
        return self._ray.get([a.pid.remote() for a in self._actors])

    def map(self, method: str, jobs: Sequence[tuple]) -> list[Any]:
        """``runner.method(*jobs[k])`` for every ``k``, on actor ``k mod workers``;
        results in job order. A dead actor is replaced and its job re-run."""
        ray = self._ray
        die, self.die_once = self.die_once, None
        n = len(self._actors)
        ran_on = [self._actors[k % n] for k in range(len(jobs))]
        refs = [a.call.remote(method, job, k == die)
                for k, (a, job) in enumerate(zip(ran_on, jobs, strict=True))]  # fmt: skip
        results: list[Any] = [None] * len(jobs)
        for k, job in enumerate(jobs):
            for attempt in range(MAX_RETRIES + 1):
                try:
                    results[k] = ray.get(refs[k])
                    break
                except ray.exceptions.RayActorError as error:
                    if attempt == MAX_RETRIES:
                        why = (str(error).strip().splitlines() or [type(error).__name__])[0]
                        raise ClusterError(f"job {k} failed on {MAX_RETRIES + 1} Ray actors "
                                           f"of {self.address}: {why}") from None  # fmt: skip
                    self.retries += 1
                    if self._actors[k % n] is ran_on[k]:  # not replaced yet by another job
                        self._replace(k % n)
                    ran_on[k] = self._actors[k % n]
                    refs[k] = ran_on[k].call.remote(method, job)
        return results

    def _replace(self, i: int) -> None:
        """A fresh actor in place of actor ``i`` (dead, or about to be killed)."""
        try:
            self._ray.kill(self._actors[i])
        except Exception:  # already gone
            pass
        self._actors[i] = self._spawn()

    def close(self) -> None:
        """Kills the actors, and shuts Ray down if this pool started or joined it."""
        ray = self._ray
        for actor in getattr(self, "_actors", []):
            try:
                ray.kill(actor)
            except Exception:  # already gone
                pass
        self._actors = []
        if self._owns_ray and ray.is_initialized():
            ray.shutdown()

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

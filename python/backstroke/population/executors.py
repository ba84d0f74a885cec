"""Where a sweep's tasks run: in this process, a pool of local processes, or a Ray cluster.

Every task is a pure function of its :class:`~.run.Task` (the body's seed travels with it), so
the rows are the same whichever executor runs them, with however many workers, in whatever
order they finish; only ``wall_s`` differs.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Protocol

from .._optional import require
from ..errors import InputError
from .orphans import die_with_parent
from .ray_address import check_ray_address
from .run import Task, run_task

__all__ = ["Executor", "LocalExecutor", "RayExecutor", "default_workers"]

Rows = list[dict[str, Any]]


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class Executor(Protocol):
    name: str
    workers: int

    def run(self, tasks: Sequence[Task], on_done: Callable[[Rows], None]) -> None:
        """Runs every task; ``on_done(rows)`` in this process as each one finishes."""
        ...


class LocalExecutor:
    """``workers`` processes on this machine (``spawn``ed: each builds its own OpenGL context
    and MuJoCo models; each ends when this process dies, however it dies:
    :func:`~.orphans.die_with_parent`); 1 runs the tasks in this process, one after the
    other."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = default_workers() if workers is None else workers
        if self.workers < 1:
            raise InputError(f"workers must be >= 1, got {self.workers}")

    def run(self, tasks: Sequence[Task], on_done: Callable[[Rows], None]) -> None:
        if self.workers == 1 or len(tasks) <= 1:
            for task in tasks:
                on_done(run_task(task))
            return
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=min(self.workers, len(tasks)),
            mp_context=ctx,
            initializer=die_with_parent,  # a killed sweep leaves no worker behind
            initargs=(os.getpid(),),
        ) as pool:
            pending = {pool.submit(run_task, t) for t in tasks}
            try:
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        on_done(fut.result())
            except BaseException:
                for fut in pending:
                    fut.cancel()
                raise


def _bootstrap_address(address: str) -> str:
    """The cluster address ``ray.init`` would connect to for ``address``: ``"auto"`` is
    ``RAY_ADDRESS`` or the last ``ray start``'s, as Ray finds it (a stale one would hang like a
    wrong one; none found: :class:`InputError`); anything else as given. Where Ray or its
    lookup is missing, ``address`` itself (``ray.init`` then says why)."""
    if address != "auto":
        return address
    try:
        from ray._private.services import get_ray_address_from_environment

        found = get_ray_address_from_environment("auto", None)
    except ConnectionError as e:  # no cluster on this node
        raise InputError(f"cannot connect to Ray at 'auto': {' '.join(str(e).split())}") from None
    except Exception:  # Ray missing, or its private lookup moved: ray.init says what it finds
        return address
    return found if isinstance(found, str) else address


class RayExecutor:
    """Ray tasks, one CPU each: ``address`` ``"auto"`` (the cluster this node belongs to), a
    cluster address (``host:port`` or ``ray://host:10001``), ``"local"`` (start a Ray instance
    on this machine with ``workers`` CPUs), or None (a Ray already initialised by the caller).
    Every node needs the same backstroke installed (and ``anny``/``body-models`` for ANNY)."""

    name = "ray"

    def __init__(self, address: str | None = "auto", workers: int | None = None) -> None:
        self.address = address
        self.workers = default_workers() if workers is None else workers
        self._started = False
        self._address_answered = False

    def check_address(self) -> None:
        """Raises :class:`InputError` within seconds when nothing answers at the cluster
        address (Ray itself retries one for minutes: :mod:`.ray_address`); ``"local"`` and
        None pass. Once the address has answered it is not asked again (the command checks it
        before ``--out`` is made, ``ray.init`` after)."""
        if self.address is None or self.address == "local" or self._address_answered:
            return
        target = _bootstrap_address(self.address)
        check_ray_address(target, given=None if target == self.address else self.address)
        self._address_answered = True

    def _init(self) -> Any:
        ray = require("ray")
        if ray.is_initialized():
            return ray
        self.check_address()
        try:
            if self.address == "local":
                ray.init(
                    num_cpus=self.workers,
                    include_dashboard=False,
                    log_to_driver=False,
                    configure_logging=False,
                )
            elif self.address is None:
                raise InputError("no Ray instance is initialised; pass --ray auto|local|ADDRESS")
            else:
                ray.init(address=self.address, log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as e:
            msg = " ".join(str(e).split())
            raise InputError(f"cannot connect to Ray at {self.address!r}: {msg}") from None
        self._started = True
        self.workers = int(ray.cluster_resources().get("CPU", self.workers))
        return ray

    def run(self, tasks: Sequence[Task], on_done: Callable[[Rows], None]) -> None:
        ray = self._init()
        try:
            remote = ray.remote(num_cpus=1, max_retries=1)(run_task)
            pending = [remote.remote(t) for t in tasks]
            try:
                while pending:
                    done, pending = ray.wait(pending, num_returns=1)
                    for ref in done:
                        on_done(ray.get(ref))
            except BaseException:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise
        finally:
            if self._started:
                ray.shutdown()
                self._started = False

"""Where repetitions run: a local process pool, or a Ray cluster.

A backend takes the experiment's config and the repetitions still to do and yields each
``(condition, rep, record)`` as soon as it finishes, in whatever order they finish, so the runner
can write every one to disk at once. Every backend calls the same
:func:`teachrl.experiments.paper.run_repetition`, whose record depends only on the config, so the
same seeds give the same results whichever backend runs them.

:data:`BACKENDS` maps a backend's name to it (add one by adding an entry).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from teachrl.errors import UserError, require
from teachrl.experiments.paper import PaperConfig, run_repetition
from teachrl.experiments.records import RepetitionRecord
from teachrl.lifeline import die_with_parent
from teachrl.tasks import ENV_VAR

Job = tuple[str, int]
"""One repetition to run: (condition, rep)."""
Done = tuple[str, int, RepetitionRecord]
"""One finished repetition: (condition, rep, record)."""
Backend = Callable[[PaperConfig, Sequence[Job]], Iterator[Done]]
T = TypeVar("T")


def run_local(config: PaperConfig, jobs: Sequence[Job]) -> Iterator[Done]:
    """Run ``jobs`` on a pool of ``config.workers`` processes (in this process for one worker)."""
    if config.workers == 1 or len(jobs) <= 1:
        for condition, rep in jobs:
            yield condition, rep, run_repetition(config, condition, rep)
        return

    def died(call: tuple[Any, ...]) -> str:
        return f"the worker running {call[1]} repetition {call[2]} died"

    calls = [(config, condition, rep) for condition, rep in jobs]
    for (_, condition, rep), record in in_processes(run_repetition, calls, config.workers, died):
        yield condition, rep, record


def in_processes(
    fn: Callable[..., T],
    calls: Sequence[tuple[Any, ...]],
    workers: int,
    died: Callable[[tuple[Any, ...]], str],
) -> Iterator[tuple[tuple[Any, ...], T]]:
    """``fn(*call)`` for every call on a pool of ``workers`` processes; each ``(call, result)``
    as soon as it finishes, in whatever order they finish.

    Workers are started with ``spawn``: a fresh interpreter per worker, so no MuJoCo context,
    thread or lock of the parent (a progress bar's refresh thread) is inherited half-copied;
    and they die with this process, so a kill -9 of it leaves none waiting. A consumer that
    stops early (an error, Ctrl-C, SIGTERM) waits neither for the queue nor for the calls
    running: their workers are stopped at once, and a resume runs those again (waiting would
    cost minutes, a Fetch repetition, or hours, a peer's training, and keep nothing of them).

    Raises:
        UserError: a worker died (killed, or out of memory), ``died(call)`` saying which.
    """
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(calls)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=die_with_parent,
        initargs=(os.getpid(),),
    )
    pending: dict[Future[T], tuple[Any, ...]] = {pool.submit(fn, *call): call for call in calls}
    stopped = True
    try:
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                call = pending.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    raise UserError(
                        f"{died(call)} (killed, or out of memory); run the same command again "
                        "to resume"
                    ) from None
                yield call, result
        stopped = False
    finally:
        if stopped:
            _stop_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate a pool's worker processes (``terminate_workers`` from Python 3.14 on)."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(5)


def connect_ray(config: PaperConfig) -> None:
    """Start a local Ray instance, or connect to the cluster at ``config.address``.

    A cluster that cannot be reached is a :class:`UserError` in one line: what Ray's core
    prints while it retries (a line a second) is dropped then, and passed on otherwise.
    """
    ray: Any = require("ray", "ray")
    # A user's tasks (TEACHRL_TASKS) are imported again in every worker, from here too.
    tasks = os.environ.get(ENV_VAR, "")
    paths = os.pathsep.join(filter(None, (os.environ.get("PYTHONPATH"), os.getcwd())))
    runtime = {"env_vars": {ENV_VAR: tasks, "PYTHONPATH": paths}} if tasks else None
    options = {"include_dashboard": False, "log_to_driver": False, "runtime_env": runtime}
    if not config.address:
        ray.init(num_cpus=config.workers, **options)
        return
    with _stderr_held() as passed_on:
        try:
            ray.init(address=config.address, **options)
        except ConnectionError:
            raise UserError(
                f"cannot reach the Ray cluster at {config.address}: check --address, or start "
                "the cluster there (ray start --head)"
            ) from None
        passed_on.append(True)


@contextlib.contextmanager
def _stderr_held() -> Iterator[list[bool]]:
    """Hold what is written to file descriptor 2 (by C++ code too) inside the block; write it
    out after only if the block appended to the list it gives."""
    sys.stderr.flush()
    saved = os.dup(2)
    passed_on: list[bool] = []
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            yield passed_on
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            if passed_on:
                held.seek(0)
                sys.stderr.buffer.write(held.read())
                sys.stderr.flush()


def check_ray(config: PaperConfig) -> None:
    """Refuse a Ray cluster that cannot be reached before the experiment records anything
    (connect, then disconnect: the run connects again)."""
    ray: Any = require("ray", "ray")
    if config.address and not ray.is_initialized():
        connect_ray(config)
        ray.shutdown()


def run_ray(config: PaperConfig, jobs: Sequence[Job]) -> Iterator[Done]:
    """Run ``jobs`` as Ray tasks, one CPU each.

    Connects to ``config.address`` when given; otherwise uses the Ray instance this process has
    already started, or starts a local one with ``config.workers`` CPUs (and stops it after).
    Workers must have teachrl installed (a cluster's runtime environment, or a shared venv).
    """
    ray: Any = require("ray", "ray")
    started = False
    if not ray.is_initialized():
        connect_ray(config)
        started = True
    remote = ray.remote(num_cpus=1, max_retries=0)(run_repetition)
    try:
        pending = {
            remote.remote(config, condition, rep): (condition, rep) for condition, rep in jobs
        }
        try:
            while pending:
                finished, _ = ray.wait(list(pending), num_returns=1)
                for ref in finished:
                    condition, rep = pending.pop(ref)
                    try:
                        record = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        cause = getattr(exc, "cause", None)
                        if isinstance(cause, UserError):  # one line, as in this process
                            raise UserError(str(cause)) from None
                        raise
                    yield condition, rep, record
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()


BACKENDS: dict[str, Backend] = {"local": run_local, "ray": run_ray}
"""Backends by name."""


def get_backend(name: str) -> Backend:
    """The backend called ``name``, or a :class:`UserError` listing them."""
    try:
        return BACKENDS[name]
    except KeyError:
        raise UserError(f"unknown backend {name!r}; choose from {', '.join(BACKENDS)}") from None

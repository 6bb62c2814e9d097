"""Where the runs of a sweep execute: local worker processes or a Ray cluster, and the
progress bar. Each finished run's row is handed to ``emit`` as soon as it arrives.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from experiments.sweep_run import CRASHED, ERROR, SweepConfig, failed_row, run_one
from experiments.sweep_table import SweepError

__all__ = ["LocalPool", "Progress", "local_runs", "ray_runs"]


class Progress:
    """A one-line progress bar on a terminal (a line per 10 % otherwise): runs done, the
    statuses so far, runs per second and the time left."""

    def __init__(self, total: int, done: int = 0, stream: Any = None, enabled: bool = True,
                 width: int = 28, label: str = "sweep") -> None:
        self.total, self.done, self.width, self.label = total, done, width, label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.counts: dict[str, int] = {}
        self._start = time.monotonic()
        self._first = done
        self._last_decile = -1
        self.update(None)

    def update(self, status: str | None) -> None:
        if status is not None:
            self.done += 1
            self.counts[status] = self.counts.get(status, 0) + 1
        if not self.enabled:
            return
        frac = self.done / self.total if self.total else 1.0
        elapsed = time.monotonic() - self._start
        new = self.done - self._first
        rate = new / elapsed if elapsed > 0 and new else 0.0
        eta = (self.total - self.done) / rate if rate else math.nan
        filled = int(round(frac * self.width))
        statuses = " ".join(f"{k} {v}" for k, v in sorted(self.counts.items()))
        text = (f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total}"
                f" | {rate:.2f} runs/s | ETA {'?' if math.isnan(eta) else f'{eta:.0f} s'}"
                f"{' | ' + statuses if statuses else ''}")
        if self.tty:
            self.stream.write("\r" + text + "\033[K")
            self.stream.flush()
        else:
            decile = int(frac * 10)
            if decile != self._last_decile or self.done == self.total:
                self._last_decile = decile
                self.stream.write(text + "\n")
                self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _worker_init() -> None:
    """In each local worker: Ctrl-C is the parent's business (an interrupted run must not
    come back as a finished row), and a worker whose parent died exits. (The parent of a
    ``forkserver`` worker is the fork server, which exits with the sweep's process.)"""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="nhpark-sweep-parent-watch").start()


_PRELOAD = ("numpy", "scipy.integrate", "sympy", "envs", "envs.kinematic", "envs.vehicle_env",
            "controllers", "experiments.runner", "experiments.perturbations")
"""Imported once by the fork server, so that every worker starts with them loaded."""


def _warm_up(config: Mapping[str, Any]) -> int:
    """Import what a run of ``config`` needs, in every worker at start and in parallel, so
    that no run pays (or has its wall-clock budget interrupt) a first import."""
    import controllers  # noqa: F401
    import envs  # noqa: F401
    from experiments import perturbations, runner  # noqa: F401

    cfg = SweepConfig.from_dict(config)
    cfg.scenario()  # imports the controller registry
    if cfg.env == "mujoco":
        from envs import vehicle_env  # noqa: F401
    if cfg.record != "none":
        from experiments import recording  # noqa: F401
    return os.getpid()


class LocalPool:
    """The worker processes of local sweeps, kept from one sweep to the next: an atlas runs
    hundreds of small sweeps, and a new pool per sweep would pay the workers' start and
    warm-up each time. ``get`` returns the pool (started and warmed up for the sweep's
    configuration), ``rebuild`` replaces a pool broken by a dying worker, ``close`` joins
    the workers and ``kill`` stops them now. Used as a context manager it closes on a normal
    exit and kills on an exception."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._ctx = _context()  # decided once: the parent is single-threaded between pools
        self._executor: ProcessPoolExecutor | None = None

    def get(self, config: Mapping[str, Any]) -> ProcessPoolExecutor:
        if self._executor is None:
            self._executor = ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx,
                                                 initializer=_worker_init)
        for f in [self._executor.submit(_warm_up, config) for _ in range(self.workers)]:
            f.result()
        return self._executor

    def rebuild(self, config: Mapping[str, Any]) -> ProcessPoolExecutor:
        self.close()
        return self.get(config)

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)  # joins its manager thread
            self._executor = None

    def kill(self) -> None:
        if self._executor is not None:
            _kill_workers(self._executor)
            self._executor = None

    def __enter__(self) -> "LocalPool":
        return self

    def __exit__(self, kind: Any, *_: Any) -> None:
        if kind is None:
            self.close()
        else:
            self.kill()


def local_runs(cfg: SweepConfig, indices: Iterable[int], out: Path, workers: int,
               emit: Callable[[dict], None], pool: LocalPool | None = None) -> None:
    """Run ``indices`` on a process pool, ``emit`` each row as it finishes. A pool broken
    by a dying worker is rebuilt; the runs that were in flight are then retried one at a time,
    and one that breaks the pool alone becomes a ``crashed`` row. ``pool``: workers kept by
    the caller across sweeps (its own worker count is used); otherwise a pool of ``workers``
    for this sweep alone."""
    conf = cfg.to_dict()
    pending = deque(indices)
    suspects: deque[int] = deque()
    own = pool is None
    workers = workers if pool is None else pool.workers
    pool = LocalPool(workers) if pool is None else pool
    try:
        executor = pool.get(conf)
        running: dict[Future, int] = {}
        isolated = False  # the one run in flight is a suspect, alone in the pool
        while pending or suspects or running:
            if suspects:
                if not running:
                    i = suspects.popleft()
                    running[executor.submit(run_one, conf, i, str(out))] = i
                    isolated = True
            else:
                isolated = False
                # One queued run per worker besides the one it runs: a worker never waits
                # for the parent's round trip (write the row, submit the next).
                while pending and len(running) < 2 * workers:
                    i = pending.popleft()
                    running[executor.submit(run_one, conf, i, str(out))] = i
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = []
            for fut in done:
                i = running.pop(fut)
                try:
                    emit(fut.result())
                except BrokenProcessPool:
                    broken.append(i)
            if not broken:
                continue
            broken.extend(running.values())  # the rest of the pool went down with it
            running.clear()
            executor = pool.rebuild(conf)
            if isolated:
                emit(failed_row(cfg, broken[0], CRASHED,
                                "the worker process died during this run (e.g. a "
                                "segmentation fault in the simulator)"))
            else:
                suspects.extend(sorted(broken))
    except BaseException:
        pool.kill()
        raise
    finally:
        if own:
            pool.close()


def _context() -> multiprocessing.context.BaseContext:
    """``fork`` from a single-threaded parent on Linux: the workers start at once with
    everything the parent imported while validating the sweep. Otherwise (a parent with
    threads, where fork is unsafe, or another OS) ``forkserver`` with the run's modules
    preloaded. A parent that has imported Ray counts as threaded: Ray's client starts
    threads of its own (gRPC) that ``threading`` does not see, and a child forked from it
    can die at its first step."""
    if (sys.platform.startswith("linux") and threading.active_count() == 1
            and "ray" not in sys.modules):
        return multiprocessing.get_context("fork")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload([m for m in _PRELOAD if _importable(m)])
    return ctx


def _importable(module: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def _kill_workers(executor: ProcessPoolExecutor) -> None:
    """Stop the pool's worker processes now (they ignore Ctrl-C; a run may take a while)."""
    procs = getattr(executor, "_processes", None) or {}
    for proc in list(procs.values()):
        try:
            proc.terminate()
        except (OSError, AttributeError):
            pass
    executor.shutdown(wait=False, cancel_futures=True)


def ray_runs(cfg: SweepConfig, indices: Iterable[int], out: Path, workers: int,
              address: str | None, emit: Callable[[dict], None]) -> None:
    """Run ``indices`` as Ray tasks (one CPU each), at most ``workers`` in flight."""
    try:
        import ray
    except ImportError as exc:
        raise SweepError("the ray backend needs Ray: pip install 'nhpark[ray]' "
                         f"(or 'ray>=2.40'); {exc}") from None
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "configure_logging": False}
        if address is None:
            kwargs["num_cpus"] = workers
        ray.init(address=address, **kwargs)
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(run_one)
        conf = cfg.to_dict()
        pending = deque(indices)
        running: dict[Any, int] = {}
        while pending or running:
            while pending and len(running) < workers:
                i = pending.popleft()
                running[task.remote(conf, i, str(out))] = i
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                i = running.pop(ref)
                try:
                    emit(ray.get(ref))
                except (ray.exceptions.WorkerCrashedError,
                        ray.exceptions.NodeDiedError) as exc:
                    emit(failed_row(cfg, i, CRASHED, f"the Ray worker died during this run: "
                                                      f"{type(exc).__name__}"))
                except ray.exceptions.RayTaskError as exc:
                    emit(failed_row(cfg, i, ERROR, f"Ray task error: "
                                                    f"{str(exc).splitlines()[0]}"))
    finally:
        if started:
            ray.shutdown()

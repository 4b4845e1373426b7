"""Where a study's independent runs execute: local processes, or a Dask distributed cluster.

Sweeps, fits and sensitivity studies hand a module-level function and a list of picklable items
to `Executor.map` and get the results back in the items' order, whichever executor ran them.
`LocalExecutor` forks a pool of processes on this machine (the default); `DaskExecutor` sends
the same calls to a running `dask scheduler` (`--scheduler ADDRESS`), whose workers must have
this package installed. The results are the same numbers either way: each run is deterministic.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.pool
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Any, Protocol, TextIO, TypeVar

from snake_sim.runs import warm_up

T = TypeVar("T")
R = TypeVar("R")

#: Called after each finished item with (items done, total, item index, result).
OnDone = Callable[[int, int, int, Any], None]


#: A scheduler's address: [protocol://]host:port (an IPv6 host in brackets).
ADDRESS = re.compile(r"^(?:[a-z][a-z0-9+.-]*://)?(?:\[[0-9a-fA-F:.]+\]|[^\s:/\[\]]+):\d{1,5}$")


class ExecutorError(RuntimeError):
    """The executor cannot run: no cluster extra installed, or no scheduler at the address."""


class Executor(Protocol):
    """Runs fn over items, returning results in the items' order."""

    @property
    def workers(self) -> int: ...

    def map(self, fn: Callable[[T], R], items: Sequence[T],
            on_done: OnDone | None = None) -> list[R]: ...

    def close(self) -> None: ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...


class _Closing:
    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Any:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _call(task: tuple[Callable[[Any], Any], int, Any]) -> tuple[int, Any]:
    fn, index, item = task
    return index, fn(item)


class LocalExecutor(_Closing):
    """`jobs` forked processes on this machine (one: in this process). The pool lives until close.

    Before the first fork `prepare` runs here (by default: compile the model's numba code once),
    so that the children inherit the compiled code instead of each compiling it. All of a map's
    items are queued to the pool at once, so that a busy machine's delays in this process do not
    leave the workers waiting for their next run.
    """

    def __init__(self, jobs: int | None = None,
                 prepare: Callable[[], None] | None = warm_up) -> None:
        if jobs is not None and jobs < 1:
            raise ExecutorError(f"--jobs = {jobs}: allowed is a whole number >= 1")
        self.jobs = jobs or os.cpu_count() or 1
        self._prepare = prepare
        self._pool: multiprocessing.pool.Pool | None = None

    @property
    def workers(self) -> int:
        return self.jobs

    def map(self, fn: Callable[[T], R], items: Sequence[T],
            on_done: OnDone | None = None) -> list[R]:
        items = list(items)
        results: list[Any] = [None] * len(items)
        if self.jobs == 1 or len(items) <= 1:
            for i, item in enumerate(items):
                results[i] = fn(item)
                if on_done:
                    on_done(i + 1, len(items), i, results[i])
            return results
        if self._pool is None:
            if self._prepare:
                self._prepare()
            self._pool = multiprocessing.get_context("fork").Pool(self.jobs)
        tasks = [(fn, i, item) for i, item in enumerate(items)]
        try:
            for n, (i, result) in enumerate(self._pool.imap_unordered(_call, tasks), 1):
                results[i] = result
                if on_done:
                    on_done(n, len(items), i, result)
        except BaseException:
            self._pool.terminate()  # the other runs of a failed study are of no use
            self._pool = None
            raise
        return results

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None


class DaskExecutor(_Closing):
    """The runs as tasks on a Dask distributed cluster, through a client of its scheduler."""

    def __init__(self, address: str, timeout_s: float = 30.0) -> None:
        if not ADDRESS.match(address):
            raise ExecutorError(f"--scheduler {address!r}: allowed is a scheduler address "
                                "[protocol://]host:port, e.g. tcp://127.0.0.1:8786")
        try:
            from distributed import Client
        except ImportError:
            raise ExecutorError("--scheduler needs Dask distributed: pip install "
                                "'snake_control[cluster]'") from None
        try:
            self._client = Client(address, timeout=f"{timeout_s}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise ExecutorError(f"--scheduler {address!r}: no Dask scheduler reachable there "
                                f"({type(err).__name__}: {err})") from None
        self.address = address

    @property
    def workers(self) -> int:
        """Threads on the cluster's workers now (at least 1)."""
        return max(1, int(sum(self._client.nthreads().values())))

    def map(self, fn: Callable[[T], R], items: Sequence[T],
            on_done: OnDone | None = None) -> list[R]:
        from distributed import as_completed

        items = list(items)
        if not items:
            return []
        if not self._client.nthreads():
            print(f"snake-sim: waiting for the first worker of {self.address}", file=sys.stderr,
                  flush=True)
        futures = self._client.map(fn, items, pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        results: list[Any] = [None] * len(items)
        try:
            done = as_completed(futures, loop=self._client.loop, with_results=True)
            for n, (future, result) in enumerate(done, 1):
                results[index[future.key]] = result
                if on_done:
                    on_done(n, len(items), index[future.key], result)
        except BaseException:
            self._client.cancel(futures)
            raise
        return results

    def close(self) -> None:
        self._client.close()


def make_executor(scheduler: str | None = None, jobs: int | None = None) -> LocalExecutor | \
        DaskExecutor:
    """The executor a command line asked for: `--scheduler ADDRESS` or local `--jobs`."""
    return DaskExecutor(scheduler) if scheduler else LocalExecutor(jobs)


class Progress:
    """Runs done of N and the time left, on stderr, at most once a second, and at the end
    (with `final`; without it, only if the batch printed before).

    Use it as an `on_done` callback; `describe(index, result)` may add a word about a run.
    """

    def __init__(self, label: str, stream: TextIO | None = None, every_s: float = 1.0,
                 describe: Callable[[int, Any], str] | None = None, final: bool = True) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.every_s = every_s
        self.describe = describe
        self.final = final
        self.restart()

    def restart(self, label: str | None = None) -> None:
        """A new batch: the clock starts again; nothing is printed in its first `every_s`."""
        self.label = label or self.label
        self._start = self._last = time.perf_counter()
        self._printed = False

    def __call__(self, done: int, total: int, index: int, result: Any) -> None:
        now = time.perf_counter()
        if done < total and now - self._last < self.every_s:
            return
        if done == total and not (self.final or self._printed):
            return
        self._last = now
        self._printed = True
        elapsed = now - self._start
        left = elapsed / done * (total - done)
        detail = f" {self.describe(index, result)}" if self.describe else ""
        print(f"[{done}/{total}] {self.label}{detail}: {format_seconds(elapsed)} elapsed, "
              f"~{format_seconds(left)} left", file=self.stream, flush=True)


def format_seconds(s: float) -> str:
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{s // 60:.0f} min {s % 60:02.0f} s"
    return f"{s // 3600:.0f} h {s % 3600 / 60:02.0f} min"

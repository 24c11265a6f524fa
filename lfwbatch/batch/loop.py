"""The one per-weld batch loop under simulate, validate, limits and diagnose.

:func:`run_batch` takes the files of a batch and a small per-weld task (a module-level
function ``task(path, *args) -> item``, so it pickles to worker processes) and yields the
items as welds finish, whatever the backend:

- ``loky`` (processes on this machine, the default) and ``threading`` through joblib,
  ``dask`` (a dask.distributed cluster) through joblib's dask backend, all with
  ``return_as="generator_unordered"``; ``jobs=1`` runs in this process;
- duplicates are handled once, before any task: a byte-identical copy of an earlier file
  is not processed and gives a ``duplicate`` item, files sharing a weld id with other
  content give ``unreadable`` items naming each other (:mod:`lfwbatch.io.duplicates`, the
  same rule and message as ``check``);
- SIGTERM (like SIGINT) stops the batch: the workers are killed, this run's temporary
  files are removed, and :class:`Interrupted` is raised (exit code 128 + signal);
- a run's start removes temporary files under its output folder left by killed runs
  (:func:`lfwbatch.io.store.remove_temp_files`); a worker whose parent process died
  stops before its next weld instead of writing on.

Items come in completion order; callers sort them, so results do not depend on ``jobs``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from lfwbatch.errors import Interrupted, LfwError
from lfwbatch.io.duplicates import find_duplicates
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.problems import Problems
from lfwbatch.io.store import remove_temp_files

T = TypeVar("T")
BACKENDS = ("loky", "threading", "dask")
#: How long [s] to wait for killed workers to be gone before removing their temp files.
WORKER_EXIT_WAIT_S = 3.0


def _raise_interrupted(signum: int, _frame: object) -> None:
    raise Interrupted(signum)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGTERM and SIGINT raise :class:`Interrupted` in the main thread for the block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def check_backend(jobs: int, backend: str, scheduler: str | None = None) -> None:
    """A bad --backend, --jobs, or a --scheduler without --backend dask is an error."""
    if scheduler and backend != "dask":
        raise LfwError(
            f"--scheduler {scheduler} is for --backend dask: add --backend dask to run on that "
            "cluster, or drop --scheduler to run on this machine"
        )
    if backend not in BACKENDS:
        raise LfwError(f"unknown --backend {backend!r}; use loky, threading or dask")
    if jobs == 0 or jobs < -1:
        raise LfwError(f"--jobs must be 1 or more (or -1 for every core), got {jobs}")


def run_one(task: Callable[..., T], parent_pid: int | None, path: str, *args: Any) -> T:
    """Run one task in a worker; a worker whose parent (``parent_pid``) died exits first."""
    if parent_pid is not None and os.getpid() != parent_pid and os.getppid() != parent_pid:
        os._exit(1)  # the run was killed: write nothing more
    return task(path, *args)


def _parallel(
    files: Sequence[str],
    task: Callable[..., T],
    args: tuple[Any, ...],
    jobs: int,
    backend: str,
    scheduler: str | None,
) -> Iterator[T]:
    if jobs == 1 and backend != "dask":
        for path in files:
            yield task(path, *args)
        return
    from joblib import Parallel, delayed, parallel_config

    if backend == "dask":
        try:
            from dask.distributed import Client
        except ImportError:
            raise LfwError(
                "--backend dask needs dask.distributed: pip install 'lfwbatch[cluster]'"
            ) from None
        if not scheduler:
            raise LfwError("--backend dask needs --scheduler ADDRESS (tcp://host:8786)")
        with Client(scheduler), parallel_config(backend="dask"):
            yield from Parallel(return_as="generator_unordered")(
                delayed(run_one)(task, None, p, *args) for p in files
            )
        return
    parent = os.getpid() if backend == "loky" else None
    yield from Parallel(n_jobs=jobs, backend=backend, return_as="generator_unordered")(
        delayed(run_one)(task, parent, p, *args) for p in files
    )


def start_workers(
    jobs: int, backend: str, task: Callable[..., Any], args: tuple[Any, ...]
) -> Callable[..., None] | None:
    """Start this machine's worker processes now, each running ``task(*args)`` (loading what
    the batch's tasks need: modules, the model), while this process goes on with its own
    work. Returns the function that waits for them (call it before :func:`run_parallel`,
    whose loky workers are then these), raising the first task's error unless
    ``check=False``; None when there is nothing to start: a cluster's workers (dask) are
    already running, and ``jobs`` 1 runs in this process."""
    if backend != "loky" or jobs == 1:
        return None
    from joblib import Parallel, delayed

    n = jobs if jobs > 0 else os.cpu_count() or 1
    started = Parallel(n_jobs=jobs, backend=backend, return_as="generator_unordered")(
        delayed(task)(*args) for _ in range(n)
    )

    def wait(check: bool = True) -> None:
        try:
            for _ in started:
                pass
        except Exception:
            if check:
                raise

    return wait


def release_workers() -> None:
    """Stop this machine's loky workers now, for a process whose batches are over: they
    are killed, not asked to exit, so the process does not wait at its own exit for their
    interpreters to tear down (0.4-0.5 s each with numba's and polars' modules loaded).
    Only for idle workers: every task's results are written, atomically, before it
    returns. A later batch of this process starts new workers. joblib has no public handle
    on loky's reusable executor; without one this does nothing."""
    from joblib.externals.loky import reusable_executor

    executor = getattr(reusable_executor, "_executor", None)
    if executor is not None:
        executor.shutdown(wait=False, kill_workers=True)


def _sweep_after_kill(root: Path | None) -> None:
    """Remove temp files of killed workers (waiting a moment for them to be gone)."""
    if root is None:
        return
    deadline = time.monotonic() + WORKER_EXIT_WAIT_S
    while True:
        remove_temp_files(root)
        leftovers = [p for p in root.rglob(".*.tmp-*") if p.is_file()]
        if not leftovers or time.monotonic() > deadline:
            return
        time.sleep(0.1)


def run_batch(
    files: Sequence[str | Path],
    task: Callable[..., T],
    args: tuple[Any, ...],
    skipped: Callable[[str, str, str], T],
    *,
    read: ReadOptions | None = None,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    out_root: str | Path | None = None,
    on_item: Callable[[T], None] | None = None,
) -> Iterator[T]:
    """Yield ``task(path, *args)`` for every file of the batch as it finishes, and
    ``skipped(path, status, reason)`` for every file not processed (see the module).

    ``read`` are the batch's read options (for the weld ids of the duplicate check);
    ``out_root`` the folder the tasks write into (swept of killed runs' temp files);
    ``on_item`` is called with each item as it arrives (progress).
    """
    check_backend(jobs, backend, scheduler)
    paths = [str(p) for p in files]
    root = Path(out_root) if out_root is not None else None
    if root is not None:
        remove_temp_files(root, before=time.time())
    dups = find_duplicates(paths, read)
    todo = []
    for path in paths:
        problem = dups.problem(path)
        if problem is None:
            todo.append(path)
            continue
        if problem.is_error:
            problems = Problems(path, [problem])
            item = skipped(path, "unreadable", str(problems.error()))
        else:
            item = skipped(path, "duplicate", problem.message)
        if on_item is not None:
            on_item(item)
        yield item
    yield from run_parallel(todo, task, args, jobs, backend, scheduler, root, on_item)


def run_parallel(
    paths: Sequence[str],
    task: Callable[..., T],
    args: tuple[Any, ...],
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    out_root: str | Path | None = None,
    on_item: Callable[[T], None] | None = None,
) -> Iterator[T]:
    """Yield ``task(path, *args)`` for every item of ``paths`` as it finishes, stopping the
    workers and sweeping ``out_root`` of their temp files on SIGTERM or SIGINT; no duplicate
    check (for callers that decide what is new themselves, such as the nightly run)."""
    check_backend(jobs, backend, scheduler)
    root = Path(out_root) if out_root is not None else None
    with stop_on_signals():
        results = _parallel(paths, task, args, jobs, backend, scheduler)
        try:
            for item in results:
                if on_item is not None:
                    on_item(item)
                yield item
        except BaseException:
            close = getattr(results, "close", None)
            with contextlib.suppress(BaseException):
                if close is not None:
                    close()  # joblib aborts: the workers are killed
            _sweep_after_kill(root)
            raise


def input_counts(rows: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Every input file with its state: ``{"total", "by_status": {status: n}, "files": [
    {"source", "weld_id", "status", "reason"}]}`` (the report and --json count them all)."""
    keys = ("source", "weld_id", "status", "reason")
    files = sorted(({k: r[k] for k in keys} for r in rows), key=lambda f: f["source"])
    by_status: dict[str, int] = {}
    for f in files:
        by_status[f["status"]] = by_status.get(f["status"], 0) + 1
    return {"total": len(files), "by_status": dict(sorted(by_status.items())), "files": files}

"""The one runner of work over many traces: in this process, in local processes, or on a Dask cluster.

:func:`run_tasks` calls ``fn(item)`` for every item and returns one :class:`TaskOutcome` per item,
in the order of the items, whichever way it ran:

- ``jobs=1`` (default): one after the other in this process;
- ``jobs=N``: N local processes (:class:`concurrent.futures.ProcessPoolExecutor`; ``fork`` where
  the platform has it, as :func:`pdr.io.read_traces`, else ``spawn``; ``start_method`` to choose);
- ``scheduler="tcp://HOST:PORT"`` (or a ``dask.distributed.Client``): the workers of a Dask
  cluster (``pip install pdr[cluster]``; dask is imported only then), every fault of it bounded
  in time and one :class:`~pdr.study.cluster.ClusterError` line (:mod:`pdr.study.cluster`).

``fn`` must be a module-level function and the items picklable (so that it runs under ``spawn``
and on a cluster). The runner adds no randomness: a task's seeds are in its item, so the three
ways give the same results in the same order. A task that raises is returned as a failed outcome
with its exception (or, when that cannot be pickled, a :class:`TaskError` with its type and
message); the other tasks go on.

Progress: a tqdm bar on stderr only when ``progress=True`` (the CLI asks when stderr is a
terminal); library code never shows one by default.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from pdr.errors import ConfigError
from pdr.study.cluster import ClusterError, check_scheduler

__all__ = ["TaskOutcome", "TaskError", "ClusterError", "run_tasks", "check_scheduler", "progress_wanted"]


class TaskError(Exception):
    """A task's exception that could not be sent back as itself: its type's name and its message."""


@dataclass(frozen=True)
class TaskOutcome:
    """What one task gave.

    Attributes
    ----------
    index : int
        The item's position in the items given.
    value : Any
        ``fn(item)`` when it succeeded, else None.
    error : BaseException or None
        The exception it raised (None when it succeeded).
    """

    index: int
    value: Any = None
    error: BaseException | None = None

    @property
    def ok(self) -> bool:
        """True when the task succeeded."""
        return self.error is None


def _call(fn: Callable[[Any], Any], index: int, item: Any) -> TaskOutcome:
    """``fn(item)`` as a :class:`TaskOutcome` (an exception is caught and kept, picklable)."""
    try:
        return TaskOutcome(index, fn(item))
    except Exception as e:  # noqa: BLE001 - a task's failure is its own outcome; the others go on
        try:
            pickle.loads(pickle.dumps(e))
        except Exception:  # noqa: BLE001 - an exception that does not survive pickling is described
            e = TaskError(f"{type(e).__name__}: {e}")
        return TaskOutcome(index, None, e)


def _call_packed(args: tuple[Callable[[Any], Any], int, Any]) -> TaskOutcome:
    return _call(*args)


def progress_wanted(stream: Any = None) -> bool:
    """True when ``stream`` (default stderr) is a terminal: where the CLI shows a progress bar."""
    import sys

    s = sys.stderr if stream is None else stream
    try:
        return bool(s.isatty())
    except (AttributeError, ValueError):
        return False


def _bar(total: int, progress: bool, desc: str | None) -> Any:
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="task", leave=False, dynamic_ncols=True)


def run_tasks(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    *,
    jobs: int = 1,
    scheduler: Any = None,
    progress: bool = False,
    desc: str | None = None,
    start_method: str | None = None,
) -> list[TaskOutcome]:
    """Run ``fn(item)`` for every item; one :class:`TaskOutcome` per item, in the items' order.

    Parameters
    ----------
    fn : callable
        A module-level function (picklable) of one item.
    items : sequence
        Picklable items (the seeds a task needs are in its item).
    jobs : int
        Local processes; 1 runs in this process. Ignored with ``scheduler``.
    scheduler : str or dask.distributed.Client, optional
        A Dask scheduler address ``tcp://HOST:PORT``, or a client already connected.
    progress : bool
        A tqdm progress bar on stderr.
    desc : str, optional
        The bar's label.
    start_method : {"fork", "spawn", "forkserver"}, optional
        How local processes start (default ``fork`` where available, else ``spawn``).

    Returns
    -------
    list of TaskOutcome

    Raises
    ------
    ConfigError
        ``jobs`` below 1, a bad scheduler address, dask not installed; a
        :class:`~pdr.study.cluster.ClusterError` for no scheduler there, or none with a worker.
    """
    items = list(items)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs: expected a whole number of processes >= 1, found {jobs!r}")
    bar = _bar(len(items), progress, desc)
    try:
        if scheduler is not None:
            return _run_dask(fn, items, scheduler, bar)
        n = min(jobs, len(items))
        if n <= 1:
            out = []
            for i, it in enumerate(items):
                out.append(_call(fn, i, it))
                if bar is not None:
                    bar.update(1)
            return out
        return _run_local(fn, items, n, bar, start_method)
    finally:
        if bar is not None:
            bar.close()


def _run_local(fn: Callable, items: list, n: int, bar: Any, start_method: str | None) -> list[TaskOutcome]:
    import concurrent.futures as cf
    import multiprocessing as mp

    if start_method is None:
        start_method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(start_method)
    out: list[TaskOutcome | None] = [None] * len(items)
    with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx) as ex:
        futs = {ex.submit(_call_packed, (fn, i, it)): i for i, it in enumerate(items)}
        for f in cf.as_completed(futs):
            i = futs[f]
            try:
                out[i] = f.result()
            except Exception as e:  # noqa: BLE001 - a worker that died (killed, out of memory)
                out[i] = TaskOutcome(i, None, TaskError(f"worker process failed: {type(e).__name__}: {e}"))
            if bar is not None:
                bar.update(1)
    return [o for o in out if o is not None]


def _run_dask(fn: Callable, items: list, scheduler: Any, bar: Any) -> list[TaskOutcome]:
    from pdr.study.cluster import run_on_cluster

    return run_on_cluster(_call, fn, items, scheduler, bar, lambda i, e: TaskOutcome(i, None, e))

"""Worker processes (spawn) fed from a :class:`~experiments.task_queue.GroupedQueue`: each
worker keeps what its initializer loads (an env, models) and gets the tasks of the scene it
holds while that scene has any left. ``multiprocessing.Pool`` cannot aim a task at a worker:
its ``imap`` hands consecutive tasks of one scene to alternating workers, so that every worker
builds every house; and a worker killed mid-task makes it wait forever, where this pool
restarts the worker and reports the task as failed."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Hashable, Iterator
from multiprocessing.connection import wait
from typing import Any

from experiments.task_queue import GroupedQueue


class WorkerDiedError(RuntimeError):
    """A worker process ended while it ran a task."""


def _worker_loop(tasks_in, results_out, fn: Callable, initializer: Callable | None,
                 initargs: tuple) -> None:
    if initializer is not None:
        initializer(*initargs)
    while (item := tasks_in.recv()) is not None:
        results_out.send(fn(item))


class _Worker:
    """One spawned process with its own pipes (no lock shared with other workers: a worker
    killed while it holds a shared queue's lock would block every other one)."""

    def __init__(self, ctx, fn: Callable, initializer: Callable | None, initargs: tuple):
        self.tasks, child_tasks = ctx.Pipe(duplex=False)[::-1]
        self.results, child_results = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_worker_loop, daemon=True,
                                   args=(child_tasks, child_results, fn, initializer, initargs))
        self.process.start()
        child_tasks.close()
        child_results.close()

    def stop(self) -> None:
        if self.process.is_alive():
            try:
                self.tasks.send(None)
            except OSError:
                pass
        self.process.join(timeout=10)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=5)


def run_grouped(fn: Callable[[Any], Any], tasks: list, workers: int,
                group: Callable[[Any], Hashable] = lambda t: None,
                initializer: Callable | None = None, initargs: tuple = (),
                failed: Callable[[Any, BaseException], Any] | None = None
                ) -> Iterator[tuple[Any, Any]]:
    """``(task, fn(task))`` as they finish, from ``workers`` spawned processes that each ran
    ``initializer(*initargs)`` once. A worker that dies mid-task is replaced, and
    ``(task, failed(task, WorkerDiedError))`` is yielded (``failed=None`` raises it). The
    workers are stopped when the iteration ends or is interrupted."""
    ctx = mp.get_context("spawn")  # GL contexts do not survive fork
    todo = GroupedQueue(list(enumerate(tasks)), group)
    pool = [_Worker(ctx, fn, initializer, initargs)
            for _ in range(max(1, min(workers, len(tasks))))]
    last: list[Hashable | None] = [None] * len(pool)
    busy: dict[int, tuple[int, Any]] = {}

    def submit(slot: int) -> None:
        item = todo.pop(last[slot])
        if item is not None:
            last[slot], busy[slot] = group(item[1]), item
            pool[slot].tasks.send(item[1])

    try:
        for slot in range(len(pool)):
            submit(slot)
        while busy:
            ready = set(wait([pool[s].results for s in busy]
                             + [pool[s].process.sentinel for s in busy]))
            for slot in list(busy):
                w = pool[slot]
                if w.results not in ready and w.process.sentinel not in ready:
                    continue
                try:
                    result = w.results.recv()  # (a dead worker's pipe reads end-of-file)
                except EOFError:
                    item = busy.pop(slot)
                    w.stop()
                    code = w.process.exitcode
                    pool[slot], last[slot] = _Worker(ctx, fn, initializer, initargs), None
                    error = WorkerDiedError(f"worker process {slot} ended (exit code {code}) "
                                            "while running this task")
                    if failed is None:
                        raise error from None
                    yield item[1], failed(item[1], error)
                else:
                    yield busy.pop(slot)[1], result
                submit(slot)
    finally:
        for w in pool:
            w.stop()

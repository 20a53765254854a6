"""Worker processes (spawn) fed from a :class:`~experiments.task_queue.GroupedQueue`: each
worker keeps what its initializer loads (an env, models) and gets the tasks of the scene it
holds while that scene has any left. ``multiprocessing.Pool`` cannot aim a task at a worker:
its ``imap`` hands consecutive tasks of one scene to alternating workers, so that every worker
builds every house; and a worker killed mid-task makes it wait forever, where this pool
restarts the worker and reports the task as failed."""

from __future__ import annotations

import multiprocessing as mp
import queue
from collections.abc import Callable, Hashable, Iterator
from typing import Any

from experiments.task_queue import GroupedQueue


class WorkerDiedError(RuntimeError):
    """A worker process ended while it ran a task."""


def _worker_loop(inbox, outbox, slot: int, fn: Callable, initializer: Callable | None,
                 initargs: tuple) -> None:
    if initializer is not None:
        initializer(*initargs)
    while (item := inbox.get()) is not None:
        index, task = item
        outbox.put((slot, index, fn(task)))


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
    outbox = ctx.Queue()
    todo = GroupedQueue(list(enumerate(tasks)), group)
    n = max(1, min(workers, len(tasks)))
    inboxes = [ctx.Queue() for _ in range(n)]

    def start(slot: int):
        p = ctx.Process(target=_worker_loop, daemon=True,
                        args=(inboxes[slot], outbox, slot, fn, initializer, initargs))
        p.start()
        return p

    procs = [start(slot) for slot in range(n)]
    last: list[Hashable | None] = [None] * n
    busy: dict[int, tuple[int, Any]] = {}

    def submit(slot: int) -> None:
        item = todo.pop(last[slot])
        if item is not None:
            last[slot], busy[slot] = group(item[1]), item
            inboxes[slot].put(item)

    try:
        for slot in range(n):
            submit(slot)
        while busy:
            try:
                slot, _, result = outbox.get(timeout=1.0)
            except queue.Empty:
                for slot in [s for s in busy if not procs[s].is_alive()]:
                    item, code = busy.pop(slot), procs[slot].exitcode
                    inboxes[slot] = ctx.Queue()  # (the dead worker's queue may be broken)
                    procs[slot], last[slot] = start(slot), None
                    error = WorkerDiedError(f"worker process {slot} ended (exit code {code}) "
                                            "while running this task")
                    if failed is None:
                        raise error from None
                    yield item[1], failed(item[1], error)
                    submit(slot)
                continue
            yield busy.pop(slot)[1], result
            submit(slot)
    finally:
        for inbox, p in zip(inboxes, procs, strict=True):
            if p.is_alive():
                inbox.put(None)
        for p in procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
                p.join(timeout=5)

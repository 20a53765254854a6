"""The scene-grouped process pool: every task once, a scene's tasks kept on one worker, a
worker that dies replaced and its task reported, the others finished."""

from __future__ import annotations

import os

import pytest

from experiments.process_pool import WorkerDiedError, run_grouped


def _square_with_pid(task: tuple[str, int]) -> tuple[int, int]:
    return task[1] * task[1], os.getpid()


def _dies_on_seven(task: tuple[str, int]) -> int:
    if task[1] == 7:
        os._exit(3)
    return task[1]


def test_every_task_once_and_a_scenes_tasks_on_one_worker():
    tasks = [(scene, k) for k, scene in enumerate("aabbabab")]
    out = list(run_grouped(_square_with_pid, tasks, 2, group=lambda t: t[0]))
    assert sorted(t for t, _ in out) == sorted(tasks)
    assert all(r[0] == t[1] ** 2 for t, r in out)
    # per worker, the scenes in the order it ran them: it starts on its own scene and moves
    # on only when that scene has no task left, so with two scenes it changes at most once
    runs = {}
    for t, r in out:
        runs.setdefault(r[1], []).append(t[0])
    assert len(runs) == 2 and {seq[0] for seq in runs.values()} == {"a", "b"}
    for seq in runs.values():
        assert sum(x != y for x, y in zip(seq, seq[1:], strict=False)) <= 1, runs


def test_a_dead_worker_is_replaced_and_its_task_reported():
    tasks = [("s", k) for k in range(10)]
    out = dict(run_grouped(_dies_on_seven, tasks, 2,
                           failed=lambda t, e: f"{type(e).__name__}: {e}"))
    assert {t: v for t, v in out.items() if t[1] != 7} == {t: t[1] for t in tasks if t[1] != 7}
    assert out[("s", 7)].startswith("WorkerDiedError: worker process")
    assert "exit code 3" in out[("s", 7)]
    with pytest.raises(WorkerDiedError):
        list(run_grouped(_dies_on_seven, tasks, 1))

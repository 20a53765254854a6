"""Running the experiments' tasks on a Ray cluster: actors that keep their env and models
loaded, a queue that keeps each actor on one scene while that scene has work, retries after a
lost worker or node, and files written on a worker brought back to the driver.

Ray is an optional extra (``pip install -e '.[ray]'``). ``address`` is Ray's: ``"local"``
starts a private Ray instance on this machine for the run; ``"auto"`` joins the cluster this
machine belongs to (``ray start --head`` on one machine, ``ray start --address=HEAD:6379``
on the others); ``"HOST:PORT"`` joins that head. Every node runs the project from its own
installed checkout (the same commit; ``scripts/install.sh``): Ray ships the tasks (episode
dicts, configs), not the code.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Hashable, Iterator
from pathlib import Path
from typing import Any

from experiments.task_queue import GroupedQueue
from pointnav_env.provenance import write_atomic

RAY_HELP = ("--ray needs Ray, an optional extra: pip install -e '.[ray]' "
            "(or pip install 'ray>=2.9')")


class RayMissingError(ImportError):
    """Ray is not installed; the message says how to install it."""


def import_ray() -> Any:
    """The ``ray`` module, or :class:`RayMissingError` with the install command."""
    try:
        import ray
    except ImportError as e:
        raise RayMissingError(RAY_HELP) from e
    return ray


def connect(address: str) -> Any:
    """Join (or, with ``"local"``, start) the Ray cluster at ``address``; returns ``ray``."""
    ray = import_ray()
    if ray.is_initialized():
        return ray
    if address == "local":
        ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address, log_to_driver=False)
    return ray


def ray_actors(workers: int) -> int:
    """Actors for a ``--workers`` value given with ``--ray``: itself when above 1, else 0
    (one per CPU of the cluster)."""
    return workers if workers > 1 else 0


def cluster_cpus(ray: Any) -> int:
    """CPUs of the connected cluster (all nodes)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def run_on_actors(actor_cls: type, args: tuple, tasks: list, workers: int,
                  group: Callable[[Any], Hashable] = lambda t: None, retries: int = 2,
                  failed: Callable[[Any, BaseException], Any] | None = None
                  ) -> Iterator[tuple[Any, Any]]:
    """``(task, actor.run(task))`` as they finish, from ``workers`` Ray actors
    ``actor_cls(*args)`` (one CPU each). A task whose actor died (a killed worker, a lost
    node) is retried on a fresh actor up to ``retries`` times; then, and at once when the
    task itself raised, ``(task, failed(task, error))`` is yielded (``failed=None``
    re-raises). Actors are killed when the iteration ends or is interrupted."""
    ray = import_ray()
    remote = ray.remote(num_cpus=1)(actor_cls)
    queue = GroupedQueue(list(enumerate(tasks)), group)
    actors = [remote.remote(*args) for _ in range(max(1, min(workers, len(tasks))))]
    last: list[Hashable | None] = [None] * len(actors)
    in_flight: dict[Any, tuple[int, tuple[int, Any]]] = {}
    attempts = [0] * len(tasks)

    def submit(slot: int) -> None:
        item = queue.pop(last[slot])
        if item is not None:
            last[slot] = group(item[1])
            in_flight[actors[slot].run.remote(item[1])] = (slot, item)

    def give_up(task: Any, error: BaseException) -> Any:
        if failed is None:
            raise error
        return failed(task, error)

    try:
        for slot in range(len(actors)):
            submit(slot)
        while in_flight:
            [ref], _ = ray.wait(list(in_flight), num_returns=1)
            slot, item = in_flight.pop(ref)
            try:
                yield item[1], ray.get(ref)
            except ray.exceptions.RayActorError as e:  # its process or node is gone
                ray.kill(actors[slot], no_restart=True)
                actors[slot], last[slot] = remote.remote(*args), None
                attempts[item[0]] += 1
                if attempts[item[0]] <= retries:
                    queue.push_front(item)
                else:
                    yield item[1], give_up(item[1], e)
            except ray.exceptions.RayTaskError as e:  # the task itself raised
                yield item[1], give_up(item[1], e)
            submit(slot)
    finally:
        for a in actors:
            ray.kill(a)


class FileShipper:
    """Files an actor writes under local folders, sent back once each: :meth:`new_files`
    returns ``{"<name>/<relative path>": bytes}`` for files not sent before."""

    def __init__(self, folders: dict[str, Path]) -> None:
        self.folders = folders
        self._sent: set[str] = set()

    def new_files(self) -> dict[str, bytes]:
        out = {}
        for name, root in self.folders.items():
            for p in sorted(root.rglob("*")) if root.is_dir() else []:
                key = f"{name}/{p.relative_to(root).as_posix()}"
                if p.is_file() and key not in self._sent:
                    out[key] = p.read_bytes()
                    self._sent.add(key)
        return out


def write_shipped(files: dict[str, bytes], folders: dict[str, str | None]) -> None:
    """Write files from :meth:`FileShipper.new_files` under the driver's ``folders`` (by the
    same names), each atomically, keeping any that exist already."""
    for key, data in files.items():
        name, rel = key.split("/", 1)
        root = folders.get(name)
        if root is not None and not (Path(root) / rel).exists():
            write_atomic(Path(root) / rel, data)

"""Dataset generation on Ray actors (``experiments.make_dataset --ray ADDRESS``): each house is
explored on a worker into a node-local folder; its files come back to the driver, which
writes them into the split's folder the way a local worker does (``house_<seed>.tmp``, then
an atomic rename), so that an interrupted run keeps every finished house and the files are
byte-identical to a ``--workers`` run. A house that fails is retried (a lost worker or node)
or reported, and the other houses go on."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from experiments.ray_pool import cluster_cpus, connect, run_on_actors
from indolayout.data.generate import HouseResult, build_house
from pointnav_env.provenance import write_atomic


class HouseActor:
    """One Ray actor: ``run(house task)`` -> (HouseResult, {relative path: bytes})."""

    def __init__(self, threads: int = 1) -> None:
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        os.environ["LP_NUM_THREADS"] = str(threads)
        import torch

        torch.set_num_threads(threads)
        self.local = Path(tempfile.mkdtemp(prefix="indopointnav-ray-houses-"))

    def run(self, task: tuple) -> tuple[HouseResult, dict[str, bytes]]:
        key, seed, config, _, catalog = task
        folder = self.local / key.replace("/", "_")
        result = build_house(key, seed, config, folder, catalog)
        house = folder / result.name
        files = {p.relative_to(house).as_posix(): p.read_bytes()
                 for p in sorted(house.rglob("*")) if p.is_file()}
        shutil.rmtree(house)
        return result, files


def write_house(final: Path, files: dict[str, bytes]) -> None:
    """Write a house's files as ``<final>.tmp`` and rename it to ``final`` (replacing)."""
    tmp = final.with_name(final.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    for rel, data in files.items():
        write_atomic(tmp / rel, data)
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)


class HousesFailedError(RuntimeError):
    """Some houses failed on every try; the finished ones are kept."""


def ray_house_runner(address: str, workers: int = 0, retries: int = 2
                     ) -> Callable[[list[tuple]], Iterator[HouseResult]]:
    """A runner for :func:`indolayout.data.generate.generate_dataset`: house tasks on
    ``workers`` actors (0: one per CPU of the cluster) at Ray ``address``."""

    def run(tasks: list[tuple]) -> Iterator[HouseResult]:
        ray = connect(address)
        failures = []
        for task, (result, files) in run_on_actors(
                HouseActor, (1,), tasks, workers or cluster_cpus(ray), retries=retries,
                failed=lambda t, e: (e, None)):
            if files is None:
                failures.append(f"{task[0]} house_{task[1]}: {result}")
                continue
            write_house(Path(task[3]) / result.name, files)
            yield result
        if failures:
            raise HousesFailedError(f"{len(failures)} house(s) failed (finished houses are "
                                    "kept; rerun the command to retry them): "
                                    + "; ".join(failures))

    return run

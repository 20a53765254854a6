"""PointNav episodes on Ray actors (``experiments.pointnav --ray ADDRESS``): each actor is one
worker of :mod:`experiments.pointnav_runner` (its env and agents kept loaded between
episodes), fed episodes of the scene it holds while that scene has any left. Records are
those of the process pool: an episode's randomness comes from its own seed, not from the
worker or the order. Maps and videos an actor writes on its node come back with the record
and are written into the run's folders on the driver."""

from __future__ import annotations

import dataclasses
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from experiments.pointnav_runner import RunSpec, _init_worker, error_record, play
from experiments.ray_pool import FileShipper, cluster_cpus, connect, run_on_actors, write_shipped


class EpisodeActor:
    """One Ray actor: ``run((agent, episode dict, video?))`` -> (record, new files)."""

    def __init__(self, spec: RunSpec, threads: int = 1) -> None:
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        local = Path(tempfile.mkdtemp(prefix="indopointnav-ray-"))
        self.video_dir = spec.video_dir
        folders = {"maps": local / "maps", "videos": local / "videos"}
        self.local_spec = dataclasses.replace(
            spec, maps_dir=str(folders["maps"]) if spec.maps_dir else None,
            video_dir=str(folders["videos"]) if spec.video_dir else None)
        self.shipper = FileShipper(folders)
        _init_worker(self.local_spec, threads, threads)

    def run(self, task: tuple[str, dict[str, Any], bool]) -> tuple[dict, dict[str, bytes]]:
        rec = play(task)
        if rec.get("video") and self.video_dir:  # the driver's path for the GIF
            rec["video"] = str(Path(self.video_dir) / Path(rec["video"]).name)
        return rec, self.shipper.new_files()


def run_tasks_ray(tasks: list[tuple[str, dict[str, Any], bool]], spec: RunSpec, address: str,
                  workers: int = 0, retries: int = 2) -> Iterator[dict[str, Any]]:
    """Records of ``tasks`` as they finish, from ``workers`` actors (0: one per CPU of the
    cluster) at Ray ``address``. A task lost with its worker is retried ``retries`` times,
    then recorded as an error."""
    ray = connect(address)
    n = workers or cluster_cpus(ray)
    folders = {"maps": spec.maps_dir, "videos": spec.video_dir}

    def failed(task, error: BaseException) -> tuple[dict, dict]:
        return error_record(task, error), {}

    for _, (rec, files) in run_on_actors(EpisodeActor, (spec, 1), tasks, n,
                                         group=lambda t: t[1]["scene_id"], retries=retries,
                                         failed=failed):
        write_shipped(files, folders)
        yield rec

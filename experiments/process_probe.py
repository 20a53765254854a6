"""What a process holds right now, for soak and leak checks: resident memory, open file
descriptors, threads, child processes and the OpenGL resources of this process, through
psutil (Linux, macOS, Windows) and :func:`pointnav_env.render.gl_resources`."""

from __future__ import annotations

import gc
import os
from pathlib import Path

import psutil

SHM = Path("/dev/shm")


def process_sample(pid: int | None = None) -> dict[str, float]:
    """``rss_mb`` (resident set, MiB), ``fds`` (open file descriptors; handles on Windows)
    and ``threads`` of process ``pid`` (default this one)."""
    p = psutil.Process(pid or os.getpid())
    with p.oneshot():
        fds = p.num_fds() if hasattr(p, "num_fds") else p.num_handles()
        return {"rss_mb": p.memory_info().rss / 2**20, "fds": int(fds),
                "threads": int(p.num_threads())}


def this_process_sample() -> dict[str, float]:
    """:func:`process_sample` of this process plus its GL resources (``contexts``,
    ``renderers_open``, ``gl_meshes``, ``gl_textures``) and live Python objects
    (``py_objects``, after a collection)."""
    from pointnav_env.render import gl_resources

    gc.collect()
    return {**process_sample(), **gl_resources(), "py_objects": len(gc.get_objects())}


def is_resource_tracker(p: psutil.Process) -> bool:
    """Whether ``p`` is multiprocessing's resource tracker (one per parent that used
    'spawn'; it lives as long as the parent, by design, and cleans up after it)."""
    try:
        return any("resource_tracker" in part for part in p.cmdline())
    except psutil.Error:
        return False


def live_children(pid: int | None = None) -> list[psutil.Process]:
    """Descendants of ``pid`` (default this process) still running (zombies excluded),
    multiprocessing's resource tracker excluded (:func:`is_resource_tracker`)."""
    out = []
    for c in psutil.Process(pid or os.getpid()).children(recursive=True):
        try:
            if c.status() != psutil.STATUS_ZOMBIE and not is_resource_tracker(c):
                out.append(c)
        except psutil.NoSuchProcess:
            pass
    return out


def shared_memory_entries() -> set[str]:
    """Names in ``/dev/shm`` (POSIX shared memory and semaphores); empty where it does
    not exist."""
    return {p.name for p in SHM.iterdir()} if SHM.is_dir() else set()

"""The soak tests' probes and limits: process samples, children and shared memory seen and
gone, open renderers counted, and the checks of ``experiments.soak`` / ``soak_vector`` on
hand-made sample series."""

from __future__ import annotations

import subprocess
import sys
import time
from multiprocessing import shared_memory

import pytest

from experiments import soak, soak_vector
from experiments.process_probe import live_children, process_sample, shared_memory_entries
from pointnav_env.memory import release_freed_memory
from pointnav_env.render import Renderer, gl_resources


def test_process_sample_counts_a_newly_opened_file(tmp_path):
    before = process_sample()
    with open(tmp_path / "f.txt", "w"):
        assert process_sample()["fds"] == before["fds"] + 1
    assert before["rss_mb"] > 10 and before["threads"] >= 1


def test_live_children_sees_a_running_child_and_not_a_finished_one():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert child.pid in [c.pid for c in live_children()]
    finally:
        child.kill()
        child.wait()
    assert child.pid not in [c.pid for c in live_children()]


def test_shared_memory_entries_see_a_segment_until_it_is_unlinked():
    seg = shared_memory.SharedMemory(create=True, size=4096)
    try:
        assert seg.name.lstrip("/") in shared_memory_entries()
    finally:
        seg.close()
        seg.unlink()
    assert seg.name.lstrip("/") not in shared_memory_entries()


def test_open_renderers_are_counted_until_closed():
    n = gl_resources()["renderers_open"]
    r = Renderer(16, 16)  # no GL context until the first render
    assert gl_resources()["renderers_open"] == n + 1
    r.close()
    assert gl_resources()["renderers_open"] == n


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_release_freed_memory_returns_pages_on_glibc():
    import ctypes.util

    if "musl" in (ctypes.util.find_library("c") or ""):
        pytest.skip("musl has no malloc_trim")
    blocks = [bytearray(64 * 1024) for _ in range(2000)]  # ~128 MiB in the heap
    del blocks[::2]
    before = process_sample()["rss_mb"]
    assert release_freed_memory()
    time.sleep(0.05)
    assert process_sample()["rss_mb"] < before - 32  # half the blocks' pages given back


def _rounds(n: int, rss=lambda k: 900.0, rate=lambda k: 100.0, meshes=lambda k: 15):
    cfg = soak.SoakConfig(rounds=n, warmup_rounds=2, mapper="m")
    rows = [{"rss_mb": 500.0, "fds": 6, "gl_meshes": 0, "gl_textures": 0, "contexts": 0,
             "renderers_open": 1}]
    for k in range(1, n + 1):
        rows.append({"rss_mb": rss(k), "fds": 8, "gl_meshes": meshes(k), "gl_textures": 6,
                     "contexts": 1, "renderers_open": 1, "steps_per_s/random": rate(k),
                     "steps_per_s/m": 25.0})
    return rows, cfg


def test_soak_checks_pass_a_flat_run_and_ignore_warm_up_growth():
    rows, cfg = _rounds(12, rss=lambda k: 700.0 if k == 1 else 900.0)
    assert all(c["ok"] for c in soak.checks(rows, cfg).values())


@pytest.mark.parametrize("series, failing", [
    (dict(rss=lambda k: 900.0 + 15 * k), "rss_growth"),          # +15 MiB a round: 900 -> 1080
    (dict(rate=lambda k: 100.0 if k < 9 else 70.0), "rate_drop/random"),
    (dict(meshes=lambda k: 15 + k), "gl_meshes_growth"),
])
def test_soak_checks_fail_growth_slowdown_and_gl_residency(series, failing):
    rows, cfg = _rounds(12, **series)
    result = soak.checks(rows, cfg)
    assert not result[failing]["ok"]
    assert [k for k, c in result.items() if not c["ok"]] == [failing]


def test_soak_checks_tolerate_one_slow_round():
    rows, cfg = _rounds(12, rate=lambda k: 60.0 if k == 11 else 100.0)
    assert soak.checks(rows, cfg)["rate_drop/random"]["ok"]  # medians, not one round


def test_vector_soak_checks_flag_every_leftover():
    cfg = soak_vector.VectorSoakConfig()
    samples = [{"steps": 100 * k, "steps_per_s": 150.0, "worker_rss_mb": 400.0}
               for k in range(1, 31)]
    clean = {"children": [], "workers_running": [], "new_shm": [], "extra_fds": 0}
    assert all(c["ok"] for c in soak_vector.checks(samples, clean, cfg).values())
    dirty = {"children": [123], "workers_running": [123], "new_shm": ["sem.mp-x"],
             "extra_fds": 2}
    bad = {k for k, c in soak_vector.checks(samples, dirty, cfg).items() if not c["ok"]}
    assert bad == {"left_children", "left_workers_running", "left_new_shm", "left_extra_fds"}
    grown = [{**s, "worker_rss_mb": 400.0 + 10 * k} for k, s in enumerate(samples)]
    assert not soak_vector.checks(grown, clean, cfg)["worker_rss_growth"]["ok"]

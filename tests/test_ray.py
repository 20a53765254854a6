"""Ray (slow): a local Ray head (``ray start --head --num-cpus 2`` on 127.0.0.1, stopped at
the end) runs a small PointNav evaluation and a small dataset generation with the same
records and files as ``--workers 2``; an interrupted Ray run, rerun, completes with no
duplicate or lost record; a task whose worker dies is retried, and one that always kills its
worker becomes an error row while the others finish."""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")

REPO = Path(__file__).resolve().parents[1]
RAY_CLI = Path(sys.executable).parent / "ray"
TIMING = ("second", "_ms", "time")
POINTNAV = [sys.executable, "-m", "experiments.pointnav", "--mapper", "indolayout",
            "--split", "val", "--num-scenes", "3", "--episodes-per-difficulty", "2",
            "--max-steps", "40"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def head():
    """The address of a fresh local Ray head with 2 CPUs. Ray (>= 2.61) requires a token
    on every node and client: one made here, in the environment the runs inherit."""
    saved = {k: os.environ.get(k) for k in ("RAY_AUTH_TOKEN", "RAY_ADDRESS")}
    os.environ.pop("RAY_ADDRESS", None)
    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(16)
    env = dict(os.environ)
    port = _free_port()
    subprocess.run([str(RAY_CLI), "start", "--head", "--num-cpus", "2", "--port", str(port),
                    "--node-ip-address", "127.0.0.1", "--include-dashboard=false",
                    "--disable-usage-stats"], check=True, env=env, timeout=180,
                   capture_output=True)
    yield f"127.0.0.1:{port}"
    if ray.is_initialized():
        ray.shutdown()
    subprocess.run([str(RAY_CLI), "stop", "--force"], env=env, timeout=180,
                   capture_output=True)
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def _records(folder: Path) -> dict[str, list[dict]]:
    out = {}
    for f in sorted(folder.glob("episodes_*.jsonl")):
        rows = [json.loads(line) for line in f.read_text().splitlines() if line.strip()]
        rows = [{k: v for k, v in r.items() if not any(t in k for t in TIMING)} for r in rows]
        out[f.name] = sorted(rows, key=lambda r: r["episode_id"])
    return out


def _differences(a: dict[str, list[dict]], b: dict[str, list[dict]]) -> list[str]:
    """``file episode key`` for every record field that differs (and missing records)."""
    out = [f"{f}: only in one" for f in set(a) ^ set(b)]
    for f in set(a) & set(b):
        ra, rb = ({r["episode_id"]: r for r in rows} for rows in (a[f], b[f]))
        out += [f"{f} {e}: missing in one" for e in set(ra) ^ set(rb)]
        out += [f"{f} {e} {k}: {ra[e].get(k)!r} != {rb[e].get(k)!r}"
                for e in set(ra) & set(rb) for k in set(ra[e]) | set(rb[e])
                if ra[e].get(k) != rb[e].get(k)]
    return sorted(out)


def _run(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=1200, **kw)


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pool")
    r = _run([*POINTNAV, "--workers", "2", "--out", str(out)])
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def test_pointnav_on_ray_gives_the_pool_records_and_maps(head, pool_run, tmp_path):
    r = _run([*POINTNAV, "--ray", head, "--out", str(tmp_path)])
    assert r.returncode == 0, r.stderr[-2000:]
    ours, theirs = _records(tmp_path), _records(pool_run)
    assert set(ours) == {"episodes_follower.jsonl", "episodes_indolayout.jsonl"}
    assert not _differences(ours, theirs)
    assert all(rec["error"] is None for rows in ours.values() for rec in rows)
    maps = sorted(p.name for p in (pool_run / "maps").iterdir())
    assert maps and maps == sorted(p.name for p in (tmp_path / "maps").iterdir())
    for name in maps:
        assert (pool_run / "maps" / name).read_bytes() == (tmp_path / "maps" / name).read_bytes()
    assert "episodes on Ray" in r.stderr  # the one progress bar over the cluster


def test_an_interrupted_ray_run_resumes_without_duplicates_or_losses(head, pool_run, tmp_path):
    proc = subprocess.Popen([*POINTNAV, "--ray", head, "--out", str(tmp_path)], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    records = tmp_path / "episodes_indolayout.jsonl"
    deadline = time.time() + 600
    while time.time() < deadline and proc.poll() is None:
        if records.exists() and len(records.read_text().splitlines()) >= 2:
            break
        time.sleep(0.5)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    proc.wait(timeout=120)
    partial = sum(len(rows) for rows in _records(tmp_path).values())
    assert 0 < partial < sum(len(rows) for rows in _records(pool_run).values())
    r = _run([*POINTNAV, "--ray", head, "--out", str(tmp_path)])
    assert r.returncode == 0, r.stderr[-2000:]
    done = _records(tmp_path)
    for rows in done.values():
        ids = [rec["episode_id"] for rec in rows]
        assert len(ids) == len(set(ids))  # no duplicate
    assert not _differences(done, _records(pool_run))  # none lost, none changed


def test_make_dataset_on_ray_writes_the_pool_files(head, tmp_path):
    base = [sys.executable, "-m", "experiments.make_dataset", "--preset", "tiny",
            "--splits", "main/val", "--houses-per-split", "3", "--no-progress"]
    for name, extra in (("pool", ["--workers", "2"]), ("ray", ["--ray", head])):
        r = _run([*base, *extra, "--out", str(tmp_path / name)])
        assert r.returncode == 0, r.stderr[-2000:]
    files = {name: {p.relative_to(tmp_path / name): p.read_bytes()
                    for p in sorted((tmp_path / name).rglob("*"))
                    if p.is_file() and any(part.startswith("house_") for part in p.parts)}
             for name in ("pool", "ray")}
    assert len(files["pool"]) > 3 * 20  # 3 houses of 20 frames, several files each
    assert files["pool"] == files["ray"]


class _DiesOnce:
    """Kills its own worker process on the first try of task 3 (a marker file remembers)."""

    def __init__(self, marker: str) -> None:
        self.marker = Path(marker)

    def run(self, task: int) -> int:
        if task == 3 and not self.marker.exists():
            self.marker.write_text("died")
            os._exit(1)
        if task == 5:
            os._exit(1)  # on every try
        return task * task


def test_a_lost_worker_is_retried_and_a_hopeless_task_becomes_an_error_row(head, tmp_path):
    from experiments.ray_pool import connect, run_on_actors

    connect(head)
    # Ray's workers cannot import this test module: send the actor class by value
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    out = dict(run_on_actors(_DiesOnce, (str(tmp_path / "marker"),), list(range(8)), 2,
                             retries=2, failed=lambda task, e: f"error: {type(e).__name__}"))
    assert (tmp_path / "marker").exists()
    assert {t: v for t, v in out.items() if t != 5} == {t: t * t for t in range(8) if t != 5}
    assert out[5].startswith("error: ") and "Actor" in out[5]

"""What produced a result: code version, machine, command; and atomic file writes."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]


def code_version() -> str:
    """``git describe``-style id of the checkout (``<sha>`` plus ``-dirty`` when a tracked
    file outside ``results/`` is modified: a run rewriting its own committed results does
    not make the code dirty), or ``"unknown"`` outside a git checkout."""
    try:
        sha = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=REPO_ROOT,
                             capture_output=True, text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                ".", ":(exclude)results"],
                               cwd=REPO_ROOT, capture_output=True, text=True, timeout=5,
                               check=True).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def cpu_model(cpuinfo: str = "/proc/cpuinfo") -> dict[str, Any]:
    """``{"cpu_model": name, "cpu_flags": [...]}`` with the flags that decide speed claims
    (avx2, avx512f, avx512_bf16, amx_bf16, avx512_vnni) present on this CPU; empty when
    ``cpuinfo`` cannot be read (not Linux)."""
    try:
        text = Path(cpuinfo).read_text()
    except OSError:
        return {}
    model, flags = "", set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name" and not model:
            model = value.strip()
        elif key.strip() == "flags" and not flags:
            flags = set(value.split())
    wanted = ("avx2", "avx512f", "avx512_bf16", "amx_bf16", "avx512_vnni")
    return {"cpu_model": model, "cpu_flags": [f for f in wanted if f in flags]}


def machine_info() -> dict[str, Any]:
    """CPU count, platform, Python and key package versions."""
    info: dict[str, Any] = {"python": sys.version.split()[0], "platform": platform.platform(),
                            "cpus": os.cpu_count(), "processor": platform.processor(),
                            **cpu_model()}
    for mod in ("numpy", "trimesh", "pyrender", "torch", "gymnasium"):
        try:
            info[mod] = str(__import__(mod).__version__)
        except Exception:
            continue
    return info


def command_name() -> str:
    """How the running entry point is invoked: ``python -m pkg.module`` for a module run
    with ``-m`` (``__main__.__spec__`` names it), else the script's file name."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    if spec is not None and spec.name and spec.name != "__main__":
        name = spec.name.removesuffix(".__main__")
        return f"python -m {name}"
    return Path(sys.argv[0]).name


def provenance(config: dict[str, Any] | None = None) -> dict[str, Any]:
    """A block to store beside every result: command line, code version, machine, config."""
    return {"command": " ".join([command_name(), *sys.argv[1:]]),
            "code_version": code_version(), "machine": machine_info(), "config": config or {}}


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename, so
    readers never see a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = data.encode() if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes owner-only files; use the usual mode
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(path: str | Path, obj: Any) -> Path:
    """:func:`write_atomic` of ``obj`` as indented JSON."""
    return write_atomic(path, json.dumps(obj, indent=2, default=str) + "\n")

"""Numeric precision by hardware: ``"auto"`` picks bfloat16 autocast only where the hardware
computes it natively, float32 elsewhere.

On a CPU without native bf16 (no ``avx512_bf16`` / ``amx_bf16``), PyTorch emulates bf16
matrix products, often slower than fp32; with AMX or AVX512-BF16 it is 2-4x faster.

    from indolayout.precision import resolve_precision, autocast_context
    precision = resolve_precision("auto")            # "bf16" or "fp32"
    with autocast_context("cpu", precision):
        logits = model(rgb)
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator
from pathlib import Path

import torch

PRECISIONS: tuple[str, ...] = ("auto", "fp32", "bf16")
BF16_CPU_FLAGS: frozenset[str] = frozenset({"avx512_bf16", "amx_bf16"})
CPUINFO = Path("/proc/cpuinfo")


def cpu_flags(cpuinfo: str) -> frozenset[str]:
    """The feature flags of the first processor in /proc/cpuinfo text (the ``flags`` line on
    x86, ``Features`` on ARM); empty when there is none."""
    for line in cpuinfo.splitlines():
        key, sep, value = line.partition(":")
        if sep and key.strip().lower() in ("flags", "features"):
            return frozenset(value.split())
    return frozenset()


def cpu_has_native_bf16(cpuinfo: str | None = None) -> bool:
    """Whether the CPU computes bf16 natively (flag ``avx512_bf16`` or ``amx_bf16``).
    ``cpuinfo``: /proc/cpuinfo text (read from the system when None; False when unreadable)."""
    if cpuinfo is None:
        cpuinfo = _read_cpuinfo()
    return bool(cpu_flags(cpuinfo) & BF16_CPU_FLAGS)


@functools.lru_cache(maxsize=1)
def _read_cpuinfo() -> str:
    try:
        return CPUINFO.read_text(errors="replace")
    except OSError:
        return ""


def cpu_description(cpuinfo: str | None = None) -> dict[str, str]:
    """``{"model_name", "flags"}`` of the first processor (empty strings when unknown): what
    a benchmark records about the machine."""
    text = _read_cpuinfo() if cpuinfo is None else cpuinfo
    out = {"model_name": "", "flags": ""}
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        key = key.strip().lower()
        if sep and key == "model name" and not out["model_name"]:
            out["model_name"] = value.strip()
        elif sep and key in ("flags", "features") and not out["flags"]:
            out["flags"] = value.strip()
    return out


def resolve_precision(requested: str, device: torch.device | str = "cpu",
                      cpuinfo: str | None = None) -> str:
    """``"auto"`` | ``"fp32"`` | ``"bf16"`` -> ``"fp32"`` or ``"bf16"``.

    ``"auto"``: on a CPU, bf16 only with native bf16 (:func:`cpu_has_native_bf16`; fp32 when
    /proc/cpuinfo cannot be read); on CUDA, bf16 when the GPU supports it. An explicit value
    is kept as asked. ``cpuinfo`` overrides /proc/cpuinfo (tests)."""
    if requested not in PRECISIONS:
        raise ValueError(f"unknown precision {requested!r}; valid: {', '.join(PRECISIONS)}")
    if requested != "auto":
        return requested
    dev = torch.device(device)
    if dev.type == "cuda":
        return "bf16" if torch.cuda.is_available() and torch.cuda.is_bf16_supported() else "fp32"
    if dev.type != "cpu":
        return "fp32"
    return "bf16" if cpu_has_native_bf16(cpuinfo) else "fp32"


@contextlib.contextmanager
def autocast_context(device: torch.device | str, precision: str) -> Iterator[None]:
    """Autocast for a resolved ``precision``: ``"fp32"`` does nothing; ``"bf16"`` runs
    ``torch.autocast`` in bfloat16 (on CUDA without bf16 support: float16). ``"auto"`` is
    resolved first."""
    dev = torch.device(device)
    precision = resolve_precision(precision, dev)
    if precision == "fp32":
        yield
        return
    dtype = torch.bfloat16
    if dev.type == "cuda" and not torch.cuda.is_bf16_supported():
        dtype = torch.float16
    with torch.autocast(dev.type, dtype=dtype):
        yield

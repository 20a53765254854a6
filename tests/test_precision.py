"""Precision by hardware: /proc/cpuinfo flag parsing, "auto" resolution, the autocast helper,
and its use by the mapper and the training config."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from indolayout import precision as prec
from indolayout.precision import (
    autocast_context,
    cpu_description,
    cpu_flags,
    cpu_has_native_bf16,
    resolve_precision,
)

SAPPHIRE_RAPIDS = """processor\t: 0
vendor_id\t: GenuineIntel
model name\t: Intel(R) Xeon(R) Platinum 8480+
flags\t\t: fpu vme sse sse2 avx2 avx512f avx512bw avx512_bf16 avx512_vnni amx_bf16 amx_tile amx_int8

processor\t: 1
model name\t: Intel(R) Xeon(R) Platinum 8480+
flags\t\t: fpu vme sse sse2 avx2 avx512f avx512bw avx512_bf16 avx512_vnni amx_bf16 amx_tile
"""
AMX_ONLY = "processor\t: 0\nflags\t\t: fpu sse2 avx2 amx_bf16 amx_tile\n"
SKYLAKE = """processor\t: 0
model name\t: Intel(R) Xeon(R) Gold 6148 CPU @ 2.40GHz
flags\t\t: fpu vme sse sse2 avx avx2 avx512f avx512dq avx512cd avx512bw avx512vl avx512_vnni
"""
ZEN2 = ("processor\t: 0\nmodel name\t: AMD EPYC 7742 64-Core Processor\n"
        "flags\t\t: fpu sse2 avx avx2 fma\n")
ARM = ("processor\t: 0\nBogoMIPS\t: 50.00\n"
       "Features\t: fp asimd evtstrm aes pmull sha1 sha2 crc32 bf16 i8mm\n")


def test_flags_are_parsed_from_the_first_processor():
    flags = cpu_flags(SAPPHIRE_RAPIDS)
    assert {"avx512_bf16", "amx_bf16", "amx_int8"} <= flags and "sse2" in flags
    assert "flags" not in flags and ":" not in flags
    assert "bf16" in cpu_flags(ARM)
    assert cpu_flags("") == frozenset() and cpu_flags("garbage without a colon") == frozenset()
    desc = cpu_description(SAPPHIRE_RAPIDS)
    assert desc["model_name"] == "Intel(R) Xeon(R) Platinum 8480+"
    assert desc["flags"].startswith("fpu vme") and desc["flags"].endswith("amx_int8")
    assert cpu_description("") == {"model_name": "", "flags": ""}


@pytest.mark.parametrize(
    "text, native",
    [
        (SAPPHIRE_RAPIDS, True),
        (AMX_ONLY, True),
        (SKYLAKE, False),
        (ZEN2, False),
        (ARM, False),
        ("", False),
    ],
)
def test_auto_picks_bf16_only_with_native_bf16(text, native):
    assert cpu_has_native_bf16(text) is native
    assert resolve_precision("auto", "cpu", cpuinfo=text) == ("bf16" if native else "fp32")
    # an explicit request is kept whatever the hardware
    assert resolve_precision("fp32", "cpu", cpuinfo=text) == "fp32"
    assert resolve_precision("bf16", "cpu", cpuinfo=text) == "bf16"


def test_unreadable_cpuinfo_falls_back_to_fp32(monkeypatch, tmp_path):
    monkeypatch.setattr(prec, "CPUINFO", tmp_path / "missing")
    prec._read_cpuinfo.cache_clear()
    try:
        assert not cpu_has_native_bf16()
        assert resolve_precision("auto") == "fp32"
    finally:
        prec._read_cpuinfo.cache_clear()


def test_unknown_precision_is_named():
    with pytest.raises(ValueError, match="auto, fp32, bf16"):
        resolve_precision("fp16")
    from indolayout.train import get_train_config

    with pytest.raises(ValueError, match="precision"):
        get_train_config("tiny", precision="half")


def test_autocast_context_sets_the_dtype():
    a, b = torch.rand(4, 8), torch.rand(8, 4)
    with autocast_context("cpu", "fp32"):
        assert (a @ b).dtype == torch.float32
    with autocast_context("cpu", "bf16"):
        assert (a @ b).dtype == torch.bfloat16
    with autocast_context("cpu", "auto"):
        expect = torch.bfloat16 if resolve_precision("auto") == "bf16" else torch.float32
        assert (a @ b).dtype == expect


def test_learned_mapper_precision(tmp_path):
    from agents.mappers import make_mapper
    from indolayout.checkpoints import save_checkpoint
    from indolayout.models import build_model

    torch.manual_seed(0)
    path = save_checkpoint(tmp_path / "m.pt", "indolayout", build_model("indolayout"))
    obs = {"rgb": np.random.default_rng(0).integers(0, 255, (128, 128, 3), dtype=np.uint8)}
    fp32 = make_mapper(str(path), precision="fp32")
    bf16 = make_mapper(str(path), precision="bf16")
    assert fp32.precision == "fp32" and bf16.precision == "bf16"
    assert make_mapper(str(path)).precision == resolve_precision("auto")
    p32, p16 = fp32.predict(obs), bf16.predict(obs)
    assert p32.dtype == p16.dtype == np.float32 and not np.array_equal(p32, p16)
    assert np.abs(p32 - p16).max() < 0.1
    with pytest.raises(ValueError, match="precision"):
        make_mapper(str(path), precision="int4")

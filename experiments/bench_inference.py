"""Milliseconds per frame of every shipped learned mapper with every engine, side by side in
one run, at batch 1 through the ``Mapper`` interface (RGB uint8 in, probabilities out).

    python -m experiments.bench_inference [--mappers indolayout,ans,occant,occant_rgbd,depth_rgb]
        [--threads 1] [--frames 30] [--rounds 3] [--out results/bench_inference.json]

Engines: ``torch fp32``, ``torch bf16`` (only where the CPU has native bf16; skipped with the
reason otherwise), ``onnxruntime fp32`` (:mod:`indolayout.onnx_backend`) and ``onnxruntime
int8 dynamic`` (the fp32 export through ONNX Runtime's ``quantize_dynamic``, weights int8,
activations quantised on the fly; speed only: ``experiments.int8_onnx`` measures accuracy and
static int8). Every mapper
and engine takes its turn within each round (a slow phase of a shared machine hits them
alike); the median of each round's mean, and its speed-up over torch fp32 in the same run.
Also Table 6.4's ratio: IndoLayout's frames per second over OccAnt RGB's, per engine. The CPU's
model and flags and the thread count are recorded.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from pointnav_env.provenance import provenance, write_atomic, write_json

ENGINES = ("torch fp32", "torch bf16", "onnxruntime fp32", "onnxruntime int8 dynamic")
MAPPERS = ("indolayout", "ans", "occant", "occant_rgbd", "depth_rgb")


def engine(name: str, kind: str) -> Callable[[dict[str, np.ndarray]], np.ndarray] | str:
    """A mapper's ``predict`` with engine ``kind``, or the reason it cannot run here."""
    from agents.mappers import make_mapper
    from indolayout.onnx_backend import OrtNetwork
    from indolayout.onnx_int8 import quantized
    from indolayout.precision import cpu_has_native_bf16

    if kind == "torch fp32":
        return make_mapper(name, precision="fp32").predict
    if kind == "torch bf16":
        if not cpu_has_native_bf16():
            return "no native bf16 on this CPU (emulated bf16 is slower than fp32)"
        return make_mapper(name, precision="bf16").predict
    mapper = make_mapper(name, backend="onnxruntime")
    if kind == "onnxruntime int8 dynamic":
        mapper.network = OrtNetwork(quantized(mapper.network.path, "dynamic"))
    return mapper.predict


def frames(n: int) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)
    return [{"rgb": rng.integers(0, 256, (128, 128, 3), dtype=np.uint8),
             "depth": rng.uniform(0.3, 5.0, (128, 128)).astype(np.float32)} for _ in range(n)]


def time_round(run: Callable, obs: list[Any]) -> float:
    """Mean ms per call of ``run`` over the inputs ``obs`` (after one warm-up call)."""
    run(obs[0])
    t0 = time.perf_counter()
    for o in obs:
        run(o)
    return 1000 * (time.perf_counter() - t0) / len(obs)


def bench(mappers: tuple[str, ...], n_frames: int, rounds: int) -> dict[str, dict[str, Any]]:
    obs = frames(n_frames)
    runs = {(m, k): engine(m, k) for m in mappers for k in ENGINES}
    times: dict[tuple[str, str], list[float]] = {key: [] for key, r in runs.items()
                                                 if callable(r)}
    for _ in tqdm(range(rounds), desc="rounds", dynamic_ncols=True):
        for key in times:
            times[key].append(time_round(runs[key], obs))
    table: dict[str, dict[str, Any]] = {}
    for (m, k), r in runs.items():
        if not callable(r):
            table.setdefault(m, {})[k] = {"skipped": r}
            continue
        ms = statistics.median(times[(m, k)])
        table.setdefault(m, {})[k] = {"ms": ms, "rounds_ms": times[(m, k)]}
    for row in table.values():
        base = row["torch fp32"]["ms"]
        for r in row.values():
            if "ms" in r:
                r["speedup_vs_torch_fp32"] = base / r["ms"]
    return table


def fps_ratio(table: dict[str, dict[str, Any]]) -> dict[str, float]:
    """Per engine: IndoLayout's frames per second over OccAnt RGB's (thesis Table 6.4)."""
    if not {"indolayout", "occant"} <= set(table):
        return {}
    return {k: table["occant"][k]["ms"] / table["indolayout"][k]["ms"]
            for k in ENGINES if "ms" in table["indolayout"][k] and "ms" in table["occant"][k]}


def markdown(table: dict[str, dict[str, Any]], ratio: dict[str, float], threads: int,
             cpu: str) -> str:
    lines = [f"# Mapper inference, ms per frame at batch 1 ({cpu}, {threads} thread(s))", "",
             "| mapper | " + " | ".join(ENGINES) + " |", "|---|" + "---|" * len(ENGINES)]
    for m, row in table.items():
        cells = [f"{row[k]['ms']:.1f} (x{row[k]['speedup_vs_torch_fp32']:.2f})" if "ms" in row[k]
                 else "skipped" for k in ENGINES]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    skipped = {k: r["skipped"] for row in table.values() for k, r in row.items() if "skipped" in r}
    for k, why in skipped.items():
        lines.append(f"\n{k}: skipped, {why}.")
    if ratio:
        lines += ["", "Table 6.4's ratio, IndoLayout FPS / OccAnt RGB FPS: "
                  + ", ".join(f"{k} {v:.2f}" for k, v in ratio.items())]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.bench_inference",
                                description=__doc__.split("\n")[0])
    p.add_argument("--mappers", default=",".join(MAPPERS))
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--out", type=Path, default=Path("results/bench_inference.json"))
    a = p.parse_args(argv)
    from indolayout.precision import cpu_description

    torch.set_num_threads(a.threads)
    mappers = tuple(m.strip() for m in a.mappers.split(",") if m.strip())
    table = bench(mappers, a.frames, a.rounds)
    ratio = fps_ratio(table)
    md = markdown(table, ratio, a.threads, cpu_description()["model_name"] or "unknown CPU")
    write_atomic(a.out.with_suffix(".md"), md)
    write_json(a.out, {"table": table, "fps_ratio_indolayout_over_occant": ratio,
                       "threads": a.threads, "provenance": provenance(vars(a))})
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

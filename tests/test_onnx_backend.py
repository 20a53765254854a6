"""ONNX Runtime against PyTorch for every shipped learned mapper (same frames, fp32), the
export cache, the backend choice, and (slow) PointNav records equal between the backends."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.mappers import LEARNED, make_mapper


@pytest.fixture(autouse=True)
def onnx_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("INDOPOINTNAV_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def _frames(n: int = 3) -> list[dict[str, np.ndarray]]:
    """Frames with structure: a floor band, a wall, noise; depth to match."""
    rng = np.random.default_rng(0)
    frames = []
    for k in range(n):
        rgb = rng.integers(0, 60, (128, 128, 3), dtype=np.uint8)
        rgb[64 + 10 * k:] += np.array([150, 120, 90], np.uint8)
        rgb[:, 20 * k: 20 * k + 30] = (200, 200, 210)
        depth = np.where(np.arange(128)[:, None] > 64, 1.0 + 0.02 * (128 - np.arange(128)),
                         3.0)[:, [0] * 128].astype(np.float32)
        frames.append({"rgb": rgb, "depth": depth})
    return frames


@pytest.mark.parametrize("name", LEARNED)
def test_onnxruntime_matches_torch_fp32(name):
    torch_mapper = make_mapper(name, precision="fp32")
    ort_mapper = make_mapper(name, backend="onnxruntime")
    assert ort_mapper.backend == "onnxruntime" and ort_mapper.network is not None
    for obs in _frames():
        a, b = torch_mapper.predict(obs), ort_mapper.predict(obs)
        assert a.shape == b.shape == (3, 128, 128) and b.dtype == np.float32
        assert np.abs(a - b).max() < 1e-3, name
        assert (a.argmax(0) == b.argmax(0)).mean() >= 0.999, name


def test_the_export_is_cached_by_weights_and_a_corrupt_file_is_redone(tmp_path, monkeypatch):
    from indolayout.onnx_backend import cached_onnx
    from indolayout.weights import resolve_checkpoint, weights_file

    monkeypatch.setenv("INDOPOINTNAV_CACHE", str(tmp_path))
    model, _ = resolve_checkpoint("ans")
    path = cached_onnx("ans", model, weights_file("ans"))
    assert path.parent == tmp_path / "onnx" and path.stat().st_size > 10_000
    stamp = path.stat().st_mtime_ns
    assert cached_onnx("ans", model, weights_file("ans")).stat().st_mtime_ns == stamp
    path.write_bytes(b"not an onnx file")
    mapper = make_mapper("ans", backend="onnxruntime")       # re-exports instead of failing
    assert path.stat().st_size > 10_000
    assert mapper.predict(_frames(1)[0]).shape == (3, 128, 128)


def test_auto_times_both_backends_and_keeps_the_faster():
    m = make_mapper("indolayout", backend="auto")
    assert set(m.backend_seconds) == {"torch", "onnxruntime"}
    assert m.backend == min(m.backend_seconds, key=m.backend_seconds.get)
    assert (m.network is None) == (m.backend == "torch")
    with pytest.raises(ValueError, match="unknown backend"):
        make_mapper("indolayout", backend="tensorrt")


@pytest.mark.slow
def test_pointnav_records_equal_between_backends(tmp_path):
    from experiments import pointnav

    timing = {"wall_seconds", "agent_ms_median", "mapper_ms_median", "fingerprint"}
    recs = {}
    for backend in ("torch", "onnxruntime"):
        out = tmp_path / backend
        assert pointnav.main(["--mapper", "indolayout", "--no-follower", "--precision", "fp32",
                              "--backend", backend, "--episodes-per-difficulty", "1",
                              "--num-scenes", "1", "--max-steps", "150", "--out", str(out)]) == 0
        lines = (out / "episodes_indolayout.jsonl").read_text().splitlines()
        recs[backend] = sorted(({k: v for k, v in json.loads(x).items() if k not in timing}
                                for x in lines), key=lambda r: r["episode_id"])
        config = json.loads((out / "config.json").read_text())
        assert config["backends"] == {"indolayout": backend}
    assert len(recs["torch"]) == 3 and recs["torch"] == recs["onnxruntime"]


def test_evaluation_with_onnxruntime_gives_torch_fp32_metrics(toy_layout_root):
    from indolayout.data.dataset import IndoSceneDataset
    from indolayout.evaluate import evaluate_model
    from indolayout.onnx_backend import load_network
    from indolayout.weights import resolve_checkpoint, weights_file

    model, _ = resolve_checkpoint("indolayout")
    ds = IndoSceneDataset(toy_layout_root, "main/val")
    ref = evaluate_model("indolayout", model, ds, bf16=False)
    ort = evaluate_model("indolayout", model, ds, bf16=False,
                         network=load_network("indolayout", model, weights_file("indolayout")))
    for key, value in ref["metrics"].items():
        assert ort["metrics"][key] == pytest.approx(value, abs=1e-4, nan_ok=True), key

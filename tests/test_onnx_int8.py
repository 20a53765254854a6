"""int8 versions of an exported network: both modes run and stay close to fp32 on the toy
frames; bad settings are named."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def ans_fp32(tmp_path_factory):
    from indolayout.onnx_backend import export_onnx
    from indolayout.weights import resolve_checkpoint

    model, _ = resolve_checkpoint("ans")
    return model, export_onnx("ans", model, tmp_path_factory.mktemp("onnx") / "ans.onnx")


def test_static_and_dynamic_int8_run_close_to_fp32(ans_fp32, toy_layout_root):
    from experiments.int8_onnx import calibration_feeds
    from indolayout.onnx_backend import OrtNetwork
    from indolayout.onnx_int8 import quantized

    model, fp32 = ans_fp32
    feeds = calibration_feeds("ans", "main/train", str(toy_layout_root), 6, 128)
    assert len(feeds) == 6 and feeds[0]["rgb"].shape == (1, 3, 128, 128)
    static = quantized(fp32, "static", feeds, calibration="minmax", fp32_head=1)
    assert quantized(fp32, "static", feeds, calibration="minmax", fp32_head=1) == static
    ref = OrtNetwork(fp32, threads=1).run(feeds[0]["rgb"])
    for path in (static, quantized(fp32, "dynamic")):
        out = OrtNetwork(path, threads=1).run(feeds[0]["rgb"])
        assert out.shape == ref.shape
        # sigmoid probabilities within a few percent of fp32's on most cells
        p, q = 1 / (1 + np.exp(-ref)), 1 / (1 + np.exp(-out))
        assert np.median(np.abs(p - q)) < 0.05, path.name


def test_bad_int8_settings_are_named(ans_fp32):
    from indolayout.onnx_int8 import quantized

    _, fp32 = ans_fp32
    with pytest.raises(ValueError, match="calibration frames"):
        quantized(fp32, "static")
    with pytest.raises(ValueError, match="unknown int8 mode"):
        quantized(fp32, "int4")
    with pytest.raises(ValueError, match="unknown calibration"):
        quantized(fp32, "static", [{"rgb": np.zeros((1, 3, 128, 128), np.float32)}],
                  calibration="kl")


def test_the_int8_command_refuses_to_calibrate_on_val():
    from experiments.int8_onnx import main

    with pytest.raises(SystemExit):
        main(["--calibration-split", "main/val"])

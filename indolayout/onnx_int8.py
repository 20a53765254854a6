"""int8 versions of an exported network (:mod:`indolayout.onnx_backend`) for ONNX Runtime:

* ``dynamic``: ``quantize_dynamic``: int8 weights, activations quantised at run time;
* ``static``: ``quantize_static`` in QDQ format: int8 weights (per channel) and activations
  (uint8) whose ranges are calibrated (min-max) on frames the caller passes, which must come
  from ``train`` houses (e.g. ``main/select``), never from ``val``.

Both are written beside the fp32 file, once per weights (and, for static, per calibration
set: its key is in the name).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np

MODES = ("dynamic", "static")


class _Frames:
    """ONNX Runtime's calibration reader over a list of input dicts."""

    def __init__(self, feeds: list[dict[str, np.ndarray]]) -> None:
        self._it: Iterator[dict[str, np.ndarray]] = iter(feeds)

    def get_next(self) -> dict[str, np.ndarray] | None:
        return next(self._it, None)


def calibration_key(feeds: list[dict[str, np.ndarray]]) -> str:
    """A short hash of the calibration inputs (part of the static file's name)."""
    h = hashlib.sha256()
    for f in feeds:
        for k in sorted(f):
            h.update(k.encode())
            h.update(np.ascontiguousarray(f[k], np.float32).tobytes())
    return h.hexdigest()[:8]


CALIBRATIONS = ("minmax", "percentile", "entropy")


def output_convs(path: Path, last: int = 1) -> list[str]:
    """Names of the graph's last ``last`` Conv nodes (the head), to keep them in fp32."""
    import onnx

    convs = [n.name for n in onnx.load(str(path)).graph.node if n.op_type == "Conv"]
    return convs[-last:] if last else []


def quantized(fp32_path: Path, mode: str,
              feeds: list[dict[str, np.ndarray]] | None = None, *,
              calibration: str = "minmax", fp32_head: int = 0) -> Path:
    """The int8 file of ``fp32_path`` in ``mode`` (made on first use). ``feeds``: the
    calibration inputs of ``static`` ({"rgb": (1, 3, S, S) float32, ...} each);
    ``calibration``: how activation ranges are set (:data:`CALIBRATIONS`); ``fp32_head``: the
    number of final Conv nodes kept in fp32."""
    from onnxruntime.quantization import (
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quant_pre_process,
        quantize_dynamic,
        quantize_static,
    )

    if mode not in MODES:
        raise ValueError(f"unknown int8 mode {mode!r}; valid: {', '.join(MODES)}")
    if mode == "static" and not feeds:
        raise ValueError("static quantisation needs calibration frames from train houses")
    if calibration not in CALIBRATIONS:
        raise ValueError(f"unknown calibration {calibration!r}; valid: {', '.join(CALIBRATIONS)}")
    tag = ("int8dyn" if mode == "dynamic" else
           f"int8qdq-{calibration}-h{fp32_head}-{calibration_key(feeds)}")
    out = fp32_path.with_name(f"{fp32_path.stem}-{tag}.onnx")
    if out.is_file():
        return out
    tmp = out.with_suffix(".tmp.onnx")
    if mode == "dynamic":
        quantize_dynamic(str(fp32_path), str(tmp), weight_type=QuantType.QInt8)
    else:
        pre = out.with_suffix(".pre.onnx")
        quant_pre_process(str(fp32_path), str(pre), skip_symbolic_shape=True)
        method = {"minmax": CalibrationMethod.MinMax, "entropy": CalibrationMethod.Entropy,
                  "percentile": CalibrationMethod.Percentile}[calibration]
        quantize_static(str(pre), str(tmp), _Frames(feeds), quant_format=QuantFormat.QDQ,
                        per_channel=True, activation_type=QuantType.QUInt8,
                        weight_type=QuantType.QInt8, calibrate_method=method,
                        nodes_to_exclude=output_convs(pre, fp32_head))
        pre.unlink(missing_ok=True)
    tmp.replace(out)
    return out

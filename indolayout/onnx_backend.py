"""ONNX Runtime inference for the layout models: export a checkpoint's network to ONNX (once,
into a cache keyed by the weights' sha256) and run it with ONNX Runtime's CPU provider.

The exported graph is the model's network: rgb (B, 3, S, S) float32 in [0, 1] (and, for
OccAnt RGBD, projection (B, 2, 128, 128)) -> the logits of
:func:`indolayout.inference.forward_logits`; for ``depth_rgb`` the graph ends at the depth
(B, 1, S, S) m and its projection to a local map runs on the CPU as in PyTorch
(:meth:`~indolayout.models.depth_net.DepthRGB.logits_from_depth`). Probabilities and classes
come from the same :func:`~indolayout.inference.logits_to_probs` /
:func:`~indolayout.inference.logits_to_classes` as the PyTorch path, so the two backends differ
only in the network's floating-point arithmetic.

Cache: ``$INDOPOINTNAV_CACHE/onnx/<sha256[:16]>-opset<N>.onnx`` (default
``~/.cache/indopointnav``; :mod:`pointnav_env.map_cache`); ``INDOPOINTNAV_CACHE=""`` exports
to a temporary folder per process.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from indolayout.inference import forward_logits
from indolayout.models import get_spec
from pointnav_env.hashing import file_sha256
from pointnav_env.map_cache import cache_dir

OPSET = 17
BACKENDS = ("torch", "onnxruntime", "auto")
INSTALL_HINT = "pip install onnxruntime (scripts/install.sh installs it)"


class NetworkPart(nn.Module):
    """The part of model ``name`` that runs in ONNX Runtime (see the module docstring)."""

    def __init__(self, name: str, model: nn.Module) -> None:
        super().__init__()
        self.name, self.model = name, model

    def forward(self, rgb: torch.Tensor, projection: torch.Tensor | None = None
                ) -> torch.Tensor:
        if self.name == "depth_rgb":
            return self.model.predict_depth(rgb)
        return forward_logits(self.name, self.model, rgb, projection)


def input_names(name: str) -> list[str]:
    return ["rgb", "projection"] if get_spec(name).needs_depth else ["rgb"]


def export_onnx(name: str, model: nn.Module, path: str | Path, opset: int = OPSET) -> Path:
    """Write model ``name``'s network (eval mode, fp32, CPU) to ``path`` as ONNX with a
    dynamic batch axis; written to a temporary file and renamed, so a reader never sees half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model = model.float().cpu().eval()
    size = int(model.config.input_size)
    args: tuple[torch.Tensor, ...] = (torch.rand(1, 3, size, size),)
    if get_spec(name).needs_depth:
        args += (torch.zeros(1, 2, 128, 128),)
    names = input_names(name)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    fastpath = torch.backends.mha.get_fastpath_enabled()
    torch.backends.mha.set_fastpath_enabled(False)  # its fused kernel has no ONNX op
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore", torch.jit.TracerWarning)  # shape checks: constant
            # the TorchScript exporter is deprecated for torch.export's (which needs
            # onnxscript); it exports every model here and ONNX Runtime runs its files
            warnings.simplefilter("ignore", DeprecationWarning)
            torch.onnx.export(NetworkPart(name, model), args, tmp, input_names=names,
                              output_names=["out"], opset_version=opset, dynamo=False,
                              dynamic_axes={n: {0: "batch"} for n in [*names, "out"]})
        os.replace(tmp, path)
    finally:
        torch.backends.mha.set_fastpath_enabled(fastpath)
        Path(tmp).unlink(missing_ok=True)
    return path


def cached_onnx(name: str, model: nn.Module, checkpoint: str | Path, opset: int = OPSET
                ) -> Path:
    """The ONNX file of ``checkpoint`` (model ``name``), exported on first use."""
    folder = cache_dir()
    folder = (folder / "onnx") if folder is not None else Path(tempfile.gettempdir()) / (
        f"indopointnav-onnx-{os.getpid()}")
    path = folder / f"{file_sha256(checkpoint)[:16]}-opset{opset}.onnx"
    if not path.is_file():
        export_onnx(name, model, path, opset)
    return path


def load_network(name: str, model: nn.Module, checkpoint: str | Path,
                 threads: int | None = None) -> OrtNetwork:
    """An :class:`OrtNetwork` of ``checkpoint``'s cached export; a cached file ONNX Runtime
    cannot read (truncated, from another exporter) is exported again, once."""
    path = cached_onnx(name, model, checkpoint)
    try:
        return OrtNetwork(path, threads)
    except ImportError:
        raise
    except Exception:  # onnxruntime raises its own exception types for a bad model file
        path.unlink(missing_ok=True)
        return OrtNetwork(cached_onnx(name, model, checkpoint), threads)


class OrtNetwork:
    """An ONNX Runtime session on one exported network (CPU provider, ``threads`` intra-op
    threads, all graph optimisations). ``run(rgb, projection)`` takes and returns float32
    numpy arrays."""

    def __init__(self, path: str | Path, threads: int | None = None) -> None:
        try:
            import onnxruntime as ort
        except ImportError as e:
            raise ImportError(f"the onnxruntime backend needs onnxruntime: {INSTALL_HINT}") from e
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads or torch.get_num_threads())
        opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.path = Path(path)
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        self.inputs = [i.name for i in self.session.get_inputs()]

    def run(self, rgb: np.ndarray, projection: np.ndarray | None = None) -> np.ndarray:
        feed = {"rgb": np.ascontiguousarray(rgb, np.float32)}
        if "projection" in self.inputs:
            if projection is None:
                raise ValueError("this network needs the depth projection (B, 2, 128, 128)")
            feed["projection"] = np.ascontiguousarray(projection, np.float32)
        return self.session.run(None, feed)[0]


def ort_logits(name: str, model: nn.Module, network: OrtNetwork, rgb: torch.Tensor,
               projection: torch.Tensor | None = None) -> torch.Tensor:
    """What :func:`~indolayout.inference.forward_logits` returns, computed by ONNX Runtime."""
    out = torch.from_numpy(network.run(rgb.cpu().numpy(), None if projection is None
                                       else projection.cpu().numpy()))
    if name == "depth_rgb":
        return model.logits_from_depth(out)
    return out

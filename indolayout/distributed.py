"""Optional PyTorch DDP plumbing for ``torchrun``; a single process needs none of it.

Under ``torchrun`` (``WORLD_SIZE`` > 1 in the environment) :func:`setup` joins the process
group (NCCL on CUDA, Gloo on CPU) and :func:`wrap` returns a ``DistributedDataParallel``
model; otherwise they return rank 0 of 1 and the model unchanged."""

from __future__ import annotations

import os

import torch
import torch.distributed as dist
from torch import nn


def setup() -> tuple[int, int, torch.device]:
    """(rank, world size, device) of this process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if torch.cuda.is_available():
        torch.cuda.set_device(local)
        device = torch.device("cuda", local)
    else:
        device = torch.device("cpu")
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    rank = dist.get_rank() if dist.is_initialized() else 0
    return rank, world, device


def wrap(model: nn.Module, device: torch.device) -> nn.Module:
    """DDP-wrap ``model`` when running distributed."""
    if not dist.is_initialized():
        return model
    ids = [device.index] if device.type == "cuda" else None
    return nn.parallel.DistributedDataParallel(model, device_ids=ids)


def broadcast(t: torch.Tensor) -> torch.Tensor:
    """Rank 0's value of ``t`` on every rank."""
    if dist.is_initialized():
        dist.broadcast(t, 0)
    return t


def cleanup() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()

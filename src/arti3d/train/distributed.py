"""Data-parallel training under torch's own launcher: ``torchrun --nproc_per_node N --no-python arti3d train ...``.

torchrun sets ``RANK``, ``WORLD_SIZE`` and ``LOCAL_RANK`` for each process; :func:`world_from_env` reads them
(a plain ``arti3d train`` is a world of one and nothing here changes its behaviour). Every process draws its
own images (its rank joins the step's seed), gradients are averaged by ``DistributedDataParallel`` (gloo on
CPU, NCCL on CUDA, one GPU per local rank), and only rank 0 writes checkpoints, logs progress and saves the
final weights; the others wait at a barrier. The effective batch is ``batch_size x WORLD_SIZE``.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import nn
from torch.nn.parallel import DistributedDataParallel

from arti3d.errors import InputError

__all__ = ["SINGLE", "World", "barrier", "device_for", "process_group", "world_from_env", "wrap_model"]


@dataclass(frozen=True, slots=True, kw_only=True)
class World:
    """This process's place among the training processes."""

    rank: int = 0
    size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        """True for the process that writes files (rank 0)."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        """True when more than one process trains."""
        return self.size > 1


#: A plain, single-process run.
SINGLE = World()


def world_from_env() -> World:
    """The World described by torchrun's environment variables (a world of one without them)."""
    try:
        size = int(os.environ.get("WORLD_SIZE", "1"))
        rank = int(os.environ.get("RANK", "0"))
        local = int(os.environ.get("LOCAL_RANK", str(rank)))
    except ValueError as exc:
        raise InputError(f"WORLD_SIZE / RANK / LOCAL_RANK must be integers ({exc})") from exc
    if size < 1 or not 0 <= rank < size or local < 0:
        raise InputError(f"inconsistent torchrun environment: RANK={rank} WORLD_SIZE={size} LOCAL_RANK={local}")
    return World(rank=rank, size=size, local_rank=local)


def device_for(world: World, device: torch.device) -> torch.device:
    """One CUDA device per local rank; CPU stays CPU."""
    if world.distributed and device.type == "cuda":
        return torch.device("cuda", world.local_rank)
    return device


@contextlib.contextmanager
def process_group(world: World, device: torch.device) -> Iterator[None]:
    """Join the process group for the duration of the block (nothing for a world of one)."""
    if not world.distributed or dist.is_initialized():
        yield
        return
    dist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo", rank=world.rank,
                            world_size=world.size)
    try:
        yield
    finally:
        dist.destroy_process_group()


def wrap_model(model: nn.Module, world: World, device: torch.device) -> nn.Module:
    """``model`` inside DistributedDataParallel for a distributed world, else ``model`` itself.

    Called again at each stage because the frozen parameters change; unused parameters are allowed (a stage
    trains a subset of the heads, and a batch may hold no label for one of them).
    """
    if not world.distributed:
        return model
    ids = [device.index] if device.type == "cuda" else None
    return DistributedDataParallel(model, device_ids=ids, find_unused_parameters=True)


def barrier(world: World) -> None:
    """Wait for every process (no-op for a world of one)."""
    if world.distributed:
        dist.barrier()

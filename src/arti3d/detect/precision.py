"""Whether this CPU runs bfloat16 natively, which decides if bf16 autocast speeds inference up or slows it down.

bf16 autocast cut the lite detector's CPU time by ~38 % on a CPU with AVX-512 BF16 / AMX, and made it ~10x
slower on an AVX2-only AMD EPYC (0.27 s fp32 against 2.9 s bf16 for MobileNetV2 features at 640x480, one
thread; benchmarks/RESULTS.md), where every bf16 operation is emulated. So autocast is used only where the CPU
reports native bf16 arithmetic.
"""

from __future__ import annotations

import functools

import torch

__all__ = ["cpu_runs_bf16"]


@functools.cache
def cpu_runs_bf16() -> bool:
    """True when torch reports AVX-512 BF16 or AMX tiles on this CPU (x86); False elsewhere and when unknown."""
    probes = ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
    for name in probes:
        probe = getattr(torch.cpu, name, None)
        try:
            if probe is not None and bool(probe()):
                return True
        except (RuntimeError, AttributeError):  # an old or foreign build: treat as unknown
            continue
    return False

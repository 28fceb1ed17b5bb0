"""The embedded default job behind ``make demo``: the shipped model on a generated clip (exact 3D ground truth,
:mod:`arti3d.demo.synthetic`) and on 3 s of real footage (our 2D annotation, :mod:`arti3d.demo.real`), each
with a pass/fail verdict per measure against tolerances stated in :mod:`arti3d.demo.checks`."""

from arti3d.demo.checks import Check
from arti3d.demo.real import REAL_ATTRIBUTION, RealDemoReport, run_real_demo
from arti3d.demo.synthetic import DEMO_SEED, DemoReport, demo_clip_criterion, describe_clip, run_demo

__all__ = ["DEMO_SEED", "REAL_ATTRIBUTION", "Check", "DemoReport", "RealDemoReport", "demo_clip_criterion",
           "describe_clip", "run_demo", "run_real_demo"]

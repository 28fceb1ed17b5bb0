"""Evaluation toolkit: the paper's protocol (spec section 6) exactly, a strict variant, and 3D metrics.

Frames and units: ``arti3d.conventions``. Entry points: :func:`evaluate_paths` (files in, report out),
:func:`format_tables` / :func:`write_report`. The metric code is pure numpy and imports only
``arti3d.results``, ``arti3d.geometry``, ``arti3d.errors`` and ``arti3d.io``, never the detector.
"""

from arti3d.eval.ea_score import EaScore, ea_score
from arti3d.eval.errors import EvalInputError
from arti3d.eval.evaluation import PROTOCOLS, SCORES, EvalConfig, EvalReport, evaluate, evaluate_paths
from arti3d.eval.ground_truth import GroundTruth, GtFrame, GtPart, load_ground_truth
from arti3d.eval.matching import LEVELS, MatchConfig, articulation_ap
from arti3d.eval.metrics3d import Metrics3D, metrics_3d
from arti3d.eval.predictions import PredictionSet, load_predictions
from arti3d.eval.recognition import auroc
from arti3d.eval.report import format_tables, write_report
from arti3d.eval.voc_ap import voc_ap

__all__ = [
    "LEVELS",
    "PROTOCOLS",
    "SCORES",
    "EaScore",
    "EvalConfig",
    "EvalInputError",
    "EvalReport",
    "GroundTruth",
    "GtFrame",
    "GtPart",
    "MatchConfig",
    "Metrics3D",
    "PredictionSet",
    "articulation_ap",
    "auroc",
    "ea_score",
    "evaluate",
    "evaluate_paths",
    "format_tables",
    "load_ground_truth",
    "load_predictions",
    "metrics_3d",
    "voc_ap",
    "write_report",
]

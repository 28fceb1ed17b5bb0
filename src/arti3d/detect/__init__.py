"""Stage 1: frames -> per-frame articulation detections (3DADN on torchvision).

``Detector.load(DEFAULT_MODEL)`` loads the shipped CPU model; ``build_model(PRESETS["official"])`` builds the
authors' architecture, into which ``arti3d convert-official`` converts their released checkpoint.
"""

from arti3d.detect.config import PRESETS, DetectorConfig
from arti3d.detect.detector import DEFAULT_MODEL, MODELS_DIR, Detector, resolve_weights
from arti3d.detect.model import ArtiRCNN, build_model
from arti3d.detect.weights import load_model, save_weights

__all__ = [
    "DEFAULT_MODEL",
    "MODELS_DIR",
    "PRESETS",
    "ArtiRCNN",
    "Detector",
    "DetectorConfig",
    "build_model",
    "load_model",
    "resolve_weights",
    "save_weights",
]

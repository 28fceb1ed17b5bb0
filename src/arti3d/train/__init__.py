"""Side tool: train the detector (staged as the paper's code, or joint) on official or synthetic data."""

from arti3d.train.config import JOINT, STAGED, AugmentConfig, DataConfig, StageConfig, TrainConfig, load_train_config
from arti3d.train.loop import TrainResult, detector_config, train
from arti3d.train.predict import predict_keyframes

__all__ = [
    "JOINT",
    "STAGED",
    "AugmentConfig",
    "DataConfig",
    "StageConfig",
    "TrainConfig",
    "TrainResult",
    "detector_config",
    "load_train_config",
    "predict_keyframes",
    "train",
]

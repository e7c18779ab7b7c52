"""Deployment: the online slip predictor, safe-mode switching, replays of logs through it.

:mod:`prepare.predict.online` is the part that runs on the robot (numpy and onnxruntime
only); importing this package imports nothing heavier.
"""

from prepare.predict.online import (
    MAX_GAP_NS,
    ModeChange,
    Prediction,
    PredictorError,
    SafeMode,
    SlipPredictor,
)

__all__ = ["MAX_GAP_NS", "ModeChange", "Prediction", "PredictorError", "SafeMode", "SlipPredictor"]

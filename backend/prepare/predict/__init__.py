"""Deployment: the online slip predictor, safe-mode switching, replays of logs through it.

:mod:`prepare.predict.online` is the part that runs on the robot (numpy and onnxruntime
only); importing this package imports nothing heavier.
"""

import importlib
from typing import TYPE_CHECKING

from prepare.predict.online import (
    MAX_GAP_NS,
    ModeChange,
    Prediction,
    PredictorError,
    SafeMode,
    SlipPredictor,
)

if TYPE_CHECKING:
    from prepare.predict._records import Deployment, DeploymentRef, RiskGrid

__all__ = [
    "Deployment",
    "DeploymentRef",
    "MAX_GAP_NS",
    "ModeChange",
    "Prediction",
    "PredictorError",
    "RiskGrid",
    "SafeMode",
    "SlipPredictor",
    "deployment",
    "latest_deployment",
    "list_deployments",
    "merge_grids",
    "predict_logs",
    "risk_png",
    "risk_svg",
    "store_deployment",
]

# the replays and risk maps need the registry, the ingest and Pillow: imported when first used,
# so that importing prepare.predict (what a robot does) stays numpy and onnxruntime only
_LAZY = {
    "Deployment": "_records",
    "DeploymentRef": "_records",
    "RiskGrid": "_records",
    "deployment": "_deploy",
    "merge_grids": "_deploy",
    "risk_png": "_deploy",
    "risk_svg": "_map",
    "predict_logs": "_replay",
    "latest_deployment": "_store",
    "list_deployments": "_store",
    "store_deployment": "_store",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"prepare.predict.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'prepare.predict' has no attribute {name!r}")

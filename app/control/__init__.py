"""The DD-PMI algorithm alone: features, Jacobian estimation, the constrained step, filters,
metrics and the controller that composes them (numpy + qpsolvers/DAQP; no I/O, no threads).

Public names are re-exported here; each lives in its own module.
"""

from __future__ import annotations

from app.control.config import ControllerConfig as ControllerConfig
from app.control.config import J0Config as J0Config
from app.control.config import paper_config as paper_config
from app.control.config import robust_config as robust_config
from app.control.constraints import KeepInRect as KeepInRect
from app.control.constraints import LinearFeatureConstraint as LinearFeatureConstraint
from app.control.constraints import NoGoRect as NoGoRect
from app.control.controller import DDPMIController as DDPMIController
from app.control.dynamic import DynamicConfig as DynamicConfig
from app.control.dynamic import DynamicDDPMIController as DynamicDDPMIController
from app.control.dynamic import dynamic_broyden_update as dynamic_broyden_update
from app.control.estimator import JacobianUpdate as JacobianUpdate
from app.control.estimator import broyden_update as broyden_update
from app.control.estimator import initial_jacobian as initial_jacobian
from app.control.features import Curvature as Curvature
from app.control.features import FeatureFunction as FeatureFunction
from app.control.features import FeatureValue as FeatureValue
from app.control.features import Overlay as Overlay
from app.control.features import RadiusOfCurvature as RadiusOfCurvature
from app.control.features import feature_error as feature_error
from app.control.filters import LowPass as LowPass
from app.control.metrics import ede as ede
from app.control.metrics import prediction_residual as prediction_residual
from app.control.metrics import ymm as ymm
from app.control.protocol import Controller as Controller
from app.control.protocol import ControllerState as ControllerState
from app.control.protocol import StepOutput as StepOutput
from app.control.shape_features import KPX as KPX
from app.control.shape_features import SShape as SShape
from app.control.shape_features import Stacked as Stacked
from app.control.shape_features import mixed_feature as mixed_feature
from app.control.step import StepResult as StepResult
from app.control.step import constrained_step as constrained_step

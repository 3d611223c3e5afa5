"""Synthesis: LQR, H-infinity (slycot; output and state feedback), LMI multi-model state feedback (cvxpy); each returns a Design."""

from .common import SynthesisInputError
from .design import Design, DesignFileError, DesignModelInfo, Status, load_design, save_design
from .hinf import (
    AssumptionReport, GeneralizedPlant, HinfAssumptionError, HinfSpec, check_hinf_assumptions, complementary_weight,
    design_hinf, hinf_norm, mixed_sensitivity, performance_weight, rolloff_weight,
)
from .hinf_state import HinfStateSpec, design_hinf_state
from .lmi import LMISpec, design_lmi
from .lqr import LQRSpec, design_lqr
from .regions import PoleRegion
from .models import DesignModel, design_model, kept_states

__all__ = [
    "SynthesisInputError", "Design", "DesignFileError", "DesignModelInfo", "Status", "load_design", "save_design",
    "LQRSpec", "design_lqr", "LMISpec", "design_lmi", "PoleRegion",
    "AssumptionReport", "GeneralizedPlant", "HinfAssumptionError", "HinfSpec", "check_hinf_assumptions",
    "complementary_weight", "design_hinf", "hinf_norm", "mixed_sensitivity", "performance_weight", "rolloff_weight",
    "HinfStateSpec", "design_hinf_state", "DesignModel", "design_model", "kept_states",
]

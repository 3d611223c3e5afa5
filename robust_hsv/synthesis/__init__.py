"""Synthesis: LQR, H-infinity (slycot) and LMI multi-model state feedback (cvxpy), each returning a Design."""

from .common import SynthesisInputError
from .design import Design, DesignFileError, DesignModelInfo, Status, load_design, save_design
from .hinf import (
    AssumptionReport, GeneralizedPlant, HinfAssumptionError, HinfSpec, check_hinf_assumptions, complementary_weight,
    design_hinf, hinf_norm, mixed_sensitivity, performance_weight, rolloff_weight,
)
from .lmi import LMISpec, design_lmi
from .lqr import LQRSpec, design_lqr
from .regions import PoleRegion
from .models import DesignModel, design_model, kept_states

__all__ = [
    "SynthesisInputError", "Design", "DesignFileError", "DesignModelInfo", "Status", "load_design", "save_design",
    "LQRSpec", "design_lqr", "LMISpec", "design_lmi", "PoleRegion",
    "AssumptionReport", "GeneralizedPlant", "HinfAssumptionError", "HinfSpec", "check_hinf_assumptions",
    "complementary_weight", "design_hinf", "hinf_norm", "mixed_sensitivity", "performance_weight", "rolloff_weight", "DesignModel", "design_model", "kept_states",
]

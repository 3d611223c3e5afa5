"""Synthesis: LQR, H-infinity (slycot; output and state feedback), LMI multi-model state feedback (cvxpy),
fixed-structure multi-model tuning from sensors, observer-based (LQG) output feedback; each returns a Design.

Each method is one module (``lqr.py``, ``hinf.py``, ``hinf_state.py``,
``lmi.py``, ``tuned/``, ``observer.py``) that registers its spec class and designer in
:mod:`.registry`; spec files, ``synthesize`` and the CLI find methods
there. May import: the plant layers (data, plant, sensors, modes, loops,
scaling, uncertainty) and the solver backends (``_slycot``, ``_cvxpy``);
never validation, report or cli.
"""

from robust_hsv.synthesis.common import SynthesisInputError
from robust_hsv.synthesis.design import Design, DesignFileError, DesignModelInfo, Status, load_design, save_design
from robust_hsv.analysis.norms import hinf_norm
from robust_hsv.synthesis.generalized import (
    AssumptionReport,
    GeneralizedPlant,
    HinfAssumptionError,
    check_hinf_assumptions,
    mixed_sensitivity,
)
from robust_hsv.synthesis.hinf import HinfSpec, design_hinf
from robust_hsv.synthesis.weights import complementary_weight, performance_weight, rolloff_weight
from robust_hsv.synthesis.hinf_state import HinfStateSpec, design_hinf_state
from robust_hsv.synthesis.lmi import LMISpec, design_lmi
from robust_hsv.synthesis.lqr import LQRSpec, design_lqr
from robust_hsv.synthesis.observer import LQGSpec, design_lqg
from robust_hsv.synthesis.tuned import TunedSpec, design_tuned
from robust_hsv.synthesis.regions import PoleRegion
from robust_hsv.synthesis.models import DesignModel, design_model, kept_states
from robust_hsv.synthesis.registry import Method, get_method, method_of, methods, register_method

__all__ = [
    "SynthesisInputError",
    "Design",
    "DesignFileError",
    "DesignModelInfo",
    "Status",
    "load_design",
    "save_design",
    "LQRSpec",
    "design_lqr",
    "LQGSpec",
    "design_lqg",
    "TunedSpec",
    "design_tuned",
    "LMISpec",
    "design_lmi",
    "PoleRegion",
    "AssumptionReport",
    "GeneralizedPlant",
    "HinfAssumptionError",
    "HinfSpec",
    "check_hinf_assumptions",
    "complementary_weight",
    "design_hinf",
    "hinf_norm",
    "mixed_sensitivity",
    "performance_weight",
    "rolloff_weight",
    "HinfStateSpec",
    "design_hinf_state",
    "DesignModel",
    "design_model",
    "kept_states",
    "Method",
    "get_method",
    "method_of",
    "methods",
    "register_method",
]

"""robust_hsv: a robust-control design workbench for an air-breathing hypersonic vehicle.

Data flows one way: ``plants/`` -> :mod:`~robust_hsv.model.data` -> :mod:`~robust_hsv.model.plant`
(the family) -> uncertainty -> synthesis -> Design -> validation -> report -> CLI.
"""

from robust_hsv.model.data import PlantData, load_plant_data, default_data_dir
from robust_hsv.errors import InputError, PlantDataError, ScheduleError, WorkbenchError
from robust_hsv.model.modes import ModeTable, Pole, PoleKind, classify_poles, modal_basis
from robust_hsv.model.plant import (
    INPUT_NAME,
    STATE_NAMES,
    Family,
    Member,
    family,
    output_groups,
    plant,
    plant_matrices,
    propulsive_increment,
    state_index,
)
from robust_hsv.scaling import StateScaling, balancing_scaling
from robust_hsv.model.sensors import mode_shape_at, mode_slope_at
from robust_hsv.uncertainty import (
    AffineModel,
    MultiPolytope,
    Polytope,
    RealParam,
    UncertainLFT,
    affine_from_family,
    fit_affine,
    lft,
    polytope,
    uncertain_plant,
)

from robust_hsv.synthesis import (
    Design,
    HinfSpec,
    HinfStateSpec,
    LMISpec,
    LQGSpec,
    LQRSpec,
    PoleRegion,
    Status,
    TunedSpec,
    design_hinf,
    design_hinf_state,
    design_lmi,
    design_lqg,
    design_lqr,
    design_model,
    design_tuned,
    load_design,
    save_design,
)
from robust_hsv.synthesis.specs import load_spec, reference_specs, synthesize
from robust_hsv.analysis.loops import closed_loop, loop_transfer
from robust_hsv.validation import Limits, Requirements, ValidationReport, validate
from robust_hsv.analysis.robust_margin import RobustMargin, robust_margin
from robust_hsv.reporting.tables import comparison_rows, format_table
from robust_hsv.reporting.summary import format_summary, summary_rows
from robust_hsv import analysis  # noqa: F401  (robust_hsv.analysis.margins: crossings and exact margins)
from robust_hsv import parallel  # noqa: F401  (executors; registers pickling of control.StateSpace for worker processes)

__version__ = "0.1.0"


def __getattr__(name):
    # robust_hsv.reporting.plots imports matplotlib: load it only when asked for
    if name == "plots":
        import importlib  # only here: plots load matplotlib on first use

        return importlib.import_module(".reporting.plots", __name__)
    raise AttributeError(f"module 'robust_hsv' has no attribute {name!r}")


__all__ = [
    "PlantData",
    "load_plant_data",
    "default_data_dir",
    "InputError",
    "PlantDataError",
    "ScheduleError",
    "WorkbenchError",
    "ModeTable",
    "Pole",
    "PoleKind",
    "classify_poles",
    "modal_basis",
    "INPUT_NAME",
    "STATE_NAMES",
    "Family",
    "Member",
    "family",
    "output_groups",
    "plant",
    "plant_matrices",
    "propulsive_increment",
    "state_index",
    "mode_shape_at",
    "mode_slope_at",
    "StateScaling",
    "balancing_scaling",
    "AffineModel",
    "MultiPolytope",
    "Polytope",
    "RealParam",
    "UncertainLFT",
    "affine_from_family",
    "fit_affine",
    "lft",
    "polytope",
    "uncertain_plant",
    "Design",
    "HinfSpec",
    "HinfStateSpec",
    "LMISpec",
    "LQGSpec",
    "LQRSpec",
    "PoleRegion",
    "Status",
    "TunedSpec",
    "design_hinf",
    "design_hinf_state",
    "design_lmi",
    "design_lqg",
    "design_lqr",
    "design_tuned",
    "design_model",
    "load_design",
    "save_design",
    "load_spec",
    "reference_specs",
    "synthesize",
    "closed_loop",
    "loop_transfer",
    "Limits",
    "Requirements",
    "ValidationReport",
    "validate",
    "RobustMargin",
    "robust_margin",
    "comparison_rows",
    "format_table",
    "summary_rows",
    "format_summary",
]

"""robust_hsv: a robust-control design workbench for an air-breathing hypersonic vehicle.

Data flows one way: ``plants/`` -> :mod:`~robust_hsv.data` -> :mod:`~robust_hsv.plant`
(the family) -> uncertainty -> synthesis -> Design -> validation -> report -> CLI.
"""

from .data import PlantData, load_plant_data, default_data_dir
from .errors import InputError, PlantDataError, ScheduleError
from .modes import ModeTable, Pole, PoleKind, classify_poles, modal_basis
from .plant import (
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
from .scaling import StateScaling, balancing_scaling
from .sensors import mode_shape_at, mode_slope_at
from .uncertainty import (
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

__version__ = "0.1.0"

__all__ = [
    "PlantData", "load_plant_data", "default_data_dir",
    "InputError", "PlantDataError", "ScheduleError",
    "ModeTable", "Pole", "PoleKind", "classify_poles", "modal_basis",
    "INPUT_NAME", "STATE_NAMES", "Family", "Member", "family", "output_groups", "plant",
    "plant_matrices", "propulsive_increment", "state_index",
    "mode_shape_at", "mode_slope_at",
    "StateScaling", "balancing_scaling",
    "AffineModel", "MultiPolytope", "Polytope", "RealParam", "UncertainLFT",
    "affine_from_family", "fit_affine", "lft", "polytope", "uncertain_plant",
]

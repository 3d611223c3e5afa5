"""The uncertainty layer: the plant family as a polytope, an affine real-parameter model and an LFT.

Builds and checks sets only; no solver is imported here (synthesis and
analysis modules consume these objects).
"""

from .affine import (
    AffineModel,
    add_actuator_bandwidth,
    add_elastic_damping,
    add_elastic_frequency,
    add_propulsive_gain,
    affine_from_family,
    fit_affine,
    uncertain_plant,
)
from .lft import UncertainLFT, lft
from .params import RealParam
from .polytope import HullCheck, MultiPolytope, Polytope, polytope

__all__ = [
    "RealParam", "AffineModel", "fit_affine", "affine_from_family", "uncertain_plant",
    "add_elastic_frequency", "add_elastic_damping", "add_actuator_bandwidth", "add_propulsive_gain",
    "UncertainLFT", "lft", "Polytope", "MultiPolytope", "HullCheck", "polytope",
]

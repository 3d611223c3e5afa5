"""The uncertainty layer: the plant family as a polytope, an affine real-parameter model and an LFT.

Holds: ``params.py`` (real parameters, delta checks and sampling), ``polytope.py``
(vertices and hull checks), ``affine.py`` (affine models fitted to the family,
structural-mode and actuator parameters), ``lft.py`` (the LFT with a real
diagonal Delta), ``_systems.py`` (the members' matrices as plain arrays).

May import: numpy, scipy, python-control, and the plant layers below it
(``errors``, ``data``, ``layout``, ``plant``, ``sensors``, ``scaling``). Never
synthesis, validation, analysis, report or cli, and no solver (slycot, cvxpy):
it builds and checks sets, and the layers above consume them.
"""

from robust_hsv.uncertainty.affine import (
    AffineModel,
    add_actuator_bandwidth,
    add_elastic_damping,
    add_elastic_frequency,
    add_propulsive_gain,
    affine_from_family,
    alpha0_set,
    fit_affine,
    structural_set,
    uncertain_plant,
)
from robust_hsv.uncertainty.lft import UncertainLFT, lft
from robust_hsv.uncertainty.params import RealParam
from robust_hsv.uncertainty.polytope import HullCheck, MultiPolytope, Polytope, polytope

__all__ = [
    "RealParam",
    "AffineModel",
    "fit_affine",
    "affine_from_family",
    "uncertain_plant",
    "alpha0_set",
    "structural_set",
    "add_elastic_frequency",
    "add_elastic_damping",
    "add_actuator_bandwidth",
    "add_propulsive_gain",
    "UncertainLFT",
    "lft",
    "Polytope",
    "MultiPolytope",
    "HullCheck",
    "polytope",
]

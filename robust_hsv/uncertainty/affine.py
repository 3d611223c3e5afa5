"""Affine parameter-dependent models: M(delta) = M0 + sum_i delta_i M_i, |delta_i| <= 1.

``M = [[A, B], [C, D]]`` packed; each delta_i is a :class:`RealParam`
normalized about the middle of its range. The model at the family's
alpha0 values is fitted by least squares (exact to rounding, since the
reconstruction is linear in alpha0); the aeroservoelastic uncertainties an
engineer always asks for are added from the plant data directly:

- ``add_elastic_frequency``: mode j's stiffness, the diagonal entry of A21 on
  eta_j, scaled by (omega/omega0)^2 in [(1 - x)^2, (1 + x)^2], so the
  frequency spans +-x % exactly while the model stays affine;
- ``add_elastic_damping``: mode j's diagonal entry of A22 scaled by 1 +- y;
- ``add_actuator_bandwidth``: the first-order stage (A33[0, 0] and B19)
  scaled by 1 +- z; the 43 Hz second-order stage is left as it is, so the
  scaling stays affine;
- ``add_propulsive_gain``: Table 2's whole propulsive contribution to A (see
  :func:`robust_hsv.model.plant.propulsive_contribution`) scaled by 1 +- g.

The normal-acceleration outputs depend on A and B; every added parameter
perturbs them consistently through :func:`robust_hsv.model.plant.output_acceleration_map`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from itertools import product

import numpy as np

from robust_hsv.model.data import N_MODES, load_plant_data
from robust_hsv.errors import InputError
from robust_hsv.model.layout import N_STATES, state_index
from robust_hsv.uncertainty.params import RealParam, check_k, check_delta, check_unique, sample_deltas  # noqa: F401 (re-exported)
from robust_hsv.uncertainty._systems import Signals, as_systems, pack, signals_of, to_ss
from robust_hsv.model.plant import output_acceleration_map, propulsive_contribution
from robust_hsv.uncertainty.lft import lft

__all__ = [
    "AffineModel",
    "fit_affine",
    "affine_from_family",
    "add_elastic_frequency",
    "add_elastic_damping",
    "add_actuator_bandwidth",
    "add_propulsive_gain",
    "uncertain_plant",
    "check_delta",
    "alpha0_set",
    "structural_set",
]


@dataclass(frozen=True)
class AffineModel:
    """An affine uncertain model ``M(delta) = M0 + sum_i delta_i M_i``.

    Attributes
    ----------
    params : tuple of RealParam
    M0 : ndarray, shape (nx + ny, nx + nu)
        The packed model at delta = 0 (the middle of every range).
    Mi : tuple of ndarray
        One packed direction per parameter.
    signals : Signals
    mach : float or None
    fit_residual : float or None
        Relative residual of the least-squares fit (max |error| / max |entry|),
        when the model was fitted.
    data : PlantData or None
        The plant data the model came from (for added parameters).
    """

    params: tuple
    M0: np.ndarray
    Mi: tuple
    signals: Signals
    mach: float | None = None
    fit_residual: float | None = None
    data: object = field(default=None, repr=False)

    def __post_init__(self):
        check_unique(self.params)
        if len(self.Mi) != len(self.params):
            raise InputError(f"{len(self.params)} parameters but {len(self.Mi)} directions")

    @property
    def nparams(self) -> int:
        return len(self.params)

    @property
    def delta_nominal(self) -> np.ndarray:
        return np.array([p.delta_nominal for p in self.params])

    def packed(self, delta, *, extrapolate=False) -> np.ndarray:
        d = check_delta(delta, self.params, extrapolate=extrapolate)
        M = self.M0.copy()
        for di, Mi in zip(d, self.Mi):
            if di != 0.0:
                M += di * Mi
        return M

    def at(self, delta, *, extrapolate=False):
        """The model (``control.StateSpace``) at a normalized delta (array or {name: delta})."""
        return to_ss(self.packed(delta, extrapolate=extrapolate), self.signals)

    def delta_of(self, **values) -> np.ndarray:
        """Normalized delta of physical parameter values; unnamed ones at their nominal."""
        names = [p.name for p in self.params]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise InputError(f"unknown parameter(s) {unknown}; the parameters are {names}")
        return np.array([p.delta(values[p.name]) if p.name in values else p.delta_nominal for p in self.params])

    def at_values(self, *, extrapolate=False, **values):
        """The model at physical parameter values, e.g. ``at_values(alpha0=0.5)``."""
        return self.at(self.delta_of(**values), extrapolate=extrapolate)

    def nominal(self):
        """The model with every parameter at its nominal value (alpha0 = 2 deg: the paper's tables)."""
        return self.at(self.delta_nominal)

    def sample(self, n: int, rng=None):
        """``n`` models at deltas drawn uniformly from [-1, 1]^p; returns (deltas, models).

        ``rng`` is a seed or ``numpy.random.Generator``: the same seed gives the same models.
        """
        deltas = sample_deltas(n, self.nparams, rng)
        return deltas, [self.at(d) for d in deltas]

    def corners(self):
        """All 2^p corner deltas of the parameter box (p <= 16)."""
        if self.nparams > 16:
            raise InputError(f"{self.nparams} parameters make 2^{self.nparams} corners; sample instead")
        return np.array(list(product((-1.0, 1.0), repeat=self.nparams)))

    def scaled(self, k: float) -> AffineModel:
        """Every range k times as wide about its middle: ``M0 + sum (k delta_i) M_i``."""
        k = check_k(k)
        return replace(self, params=tuple(p.scaled(k) for p in self.params), Mi=tuple(k * M for M in self.Mi))

    def scale_states(self, scaling) -> AffineModel:
        """The same model in scaled states (see :class:`robust_hsv.scaling.StateScaling`)."""
        n = self.signals.nx
        return replace(self, M0=scaling.packed(self.M0, n), Mi=tuple(scaling.packed(M, n) for M in self.Mi))

    def with_param(self, param: RealParam, direction: np.ndarray, offset: np.ndarray | None = None) -> AffineModel:
        """A new model with one more parameter: ``M0 + offset + delta_new * direction``."""
        if direction.shape != self.M0.shape:
            raise InputError(f"direction shape {direction.shape} does not match the model {self.M0.shape}")
        M0 = self.M0 if offset is None else self.M0 + offset
        return replace(self, params=check_unique(self.params + (param,)), M0=M0, Mi=self.Mi + (direction,))

    def with_outputs(self, names) -> AffineModel:
        """The same model keeping only the outputs ``names`` (in the model's order; a name that is a state or
        unknown is ignored, so a controller's input list can be passed as it is).

        A loop's robust margin is the loop's alone: outputs a controller does not read add channels to the LFT
        (their rows depend on the parameters) and loosen its mu bound without changing the loop.
        """
        keep = [i for i, o in enumerate(self.signals.outputs) if o in set(names)]
        n = self.signals.nx
        rows = list(range(n)) + [n + i for i in keep]
        sig = Signals(self.signals.states, self.signals.inputs, tuple(self.signals.outputs[i] for i in keep))
        return replace(self, M0=self.M0[rows], Mi=tuple(M[rows] for M in self.Mi), signals=sig)

    def lft(self):
        """The same set as an upper LFT with a real diagonal Delta (see :func:`robust_hsv.uncertainty.lft`)."""
        return lft(self)


def fit_affine(members, params, values, *, signals=None, mach=None, data=None) -> AffineModel:
    """Least-squares fit of ``M(delta) = M0 + sum delta_i M_i`` to members with known parameter values.

    Parameters
    ----------
    members : sequence of StateSpace or Member
    params : sequence of RealParam
    values : array_like, shape (len(members), len(params))
        Physical parameter values of each member.

    Returns
    -------
    AffineModel
        With ``fit_residual`` the relative residual (max |error| / max |entry|).
    """
    systems = as_systems(members)
    params = check_unique(params)
    V = np.asarray(values, dtype=float).reshape(len(systems), len(params))
    X = np.column_stack([np.ones(len(systems))] + [[p.delta(v) for v in V[:, i]] for i, p in enumerate(params)])
    if np.linalg.matrix_rank(X) < X.shape[1]:
        raise InputError(
            f"{len(systems)} members cannot determine {len(params)} parameter direction(s) plus an offset: "
            "need members at distinct values of every parameter"
        )
    Y = np.stack([pack(s).ravel() for s in systems])
    beta, *_ = np.linalg.lstsq(X, Y, rcond=None)
    # entries equal in every member are constants, exactly: no rounding noise in the
    # directions (it would inflate the LFT's repetitions r_i and blur which entries vary)
    const = np.ptp(Y, axis=0) == 0
    beta[0, const] = Y[0, const]
    beta[1:, const] = 0.0
    resid = np.max(np.abs(Y - X @ beta)) / max(np.max(np.abs(Y)), 1e-300)
    shape = pack(systems[0]).shape
    return AffineModel(
        params,
        beta[0].reshape(shape),
        tuple(b.reshape(shape) for b in beta[1:]),
        signals or signals_of(systems[0]),
        mach=mach,
        fit_residual=float(resid),
        data=data,
    )


def affine_from_family(fam, mach=None) -> AffineModel:
    """The affine model in alpha0 of one Mach number's members (alpha0 range = the members' range).

    The nominal is the schedule's (2 deg). The fit must be exact to rounding
    for the reconstruction (dA is linear in alpha0); its residual is kept in
    ``fit_residual``.
    """
    machs = sorted({m.mach for m in fam})
    if mach is None:
        if len(machs) != 1:
            raise InputError(f"the family holds Mach {machs}; pick one with mach= (Mach is not a continuous parameter)")
        mach = machs[0]
    members = [m for m in fam if m.mach == float(mach)]
    if not members:
        raise InputError(f"no member at Mach {mach}; the family holds Mach {machs}")
    a = [m.alpha0 for m in members]
    if len(set(a)) < 2:
        raise InputError(f"need members at two or more alpha0 values to fit an alpha0 model, got {a}")
    nominal = fam.data.schedule.nominal_deg
    nominal = min(max(nominal, min(a)), max(a))
    p = RealParam("alpha0", nominal, min(a), max(a), "deg", "propulsion linearization angle of attack")
    return fit_affine(members, [p], np.array(a)[:, None], mach=float(mach), data=fam.data)


# ----------------------------------------------------------------------------- added uncertainties


def _direction(model: AffineModel, dA: np.ndarray, dB: np.ndarray):
    """Packed direction [[dA, dB], [J dA, J dB]] with the acceleration outputs following A and B."""
    sig = model.signals
    sysnom = to_ss(model.M0, sig)
    J = output_acceleration_map(sysnom, data=model.data)
    return np.block([[dA, dB], [J @ dA, J @ dB]])


def _need_plant(model: AffineModel):
    if model.signals.nx != N_STATES or model.data is None:
        raise InputError("this uncertainty is defined on the 21-state plant; build the model with affine_from_family")


def _pct(x, name) -> float:
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a percentage, got {x!r}") from None
    if not np.isfinite(x) or not 0 < x < 100:
        raise InputError(f"{name} must be a percentage in (0, 100), got {x!r}")
    return x / 100.0


def _check_mode(mode) -> int:
    if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)) or not 1 <= mode <= N_MODES:
        raise InputError(f"elastic mode must be an integer 1..{N_MODES}, got {mode!r}")
    return int(mode)


def _entry_param(model, row, col, name, low, high, unit, desc):
    """A parameter scaling one entry of A: entry = a_nom * value, value in [low, high], nominal 1."""
    _need_plant(model)
    a = model.M0[row, col]
    if any(Mi[row, col] != 0 for Mi in model.Mi):
        raise InputError(f"A[{row}, {col}] already depends on another parameter; cannot scale it affinely")
    p = RealParam(name, 1.0, low, high, unit, desc)
    E = np.zeros((N_STATES, N_STATES))
    E[row, col] = a
    Z = np.zeros((N_STATES, model.signals.nu))
    unit_dir = _direction(model, E, Z)
    return model.with_param(p, p.half_range * unit_dir, (p.center - 1.0) * unit_dir)


def add_elastic_frequency(model: AffineModel, mode: int, pct: float) -> AffineModel:
    """Add mode ``mode``'s frequency +-pct % (as its stiffness ratio (omega/omega0)^2)."""
    j, x = _check_mode(mode), _pct(pct, "pct")
    row, col = state_index(f"eta{j}dot"), state_index(f"eta{j}")  # eta_j ddot row (the row of eta_j dot), eta_j
    return _entry_param(
        model,
        row,
        col,
        f"stiffness_eta{j}",
        (1 - x) ** 2,
        (1 + x) ** 2,
        "(omega/omega0)^2",
        f"elastic mode {j} frequency +-{100 * x:g} %",
    )


def add_elastic_damping(model: AffineModel, mode: int, pct: float) -> AffineModel:
    """Add mode ``mode``'s damping +-pct % (its diagonal entry of A22)."""
    j, y = _check_mode(mode), _pct(pct, "pct")
    row = col = state_index(f"eta{j}dot")  # eta_j ddot row, eta_j dot column
    return _entry_param(
        model, row, col, f"damping_eta{j}", 1 - y, 1 + y, "ratio", f"elastic mode {j} damping +-{100 * y:g} %"
    )


def add_actuator_bandwidth(model: AffineModel, pct: float) -> AffineModel:
    """Add the first-order actuator stage's bandwidth +-pct % (A33[0, 0] and B19 together)."""
    _need_plant(model)
    z = _pct(pct, "pct")
    a1 = state_index("a1")
    if any(Mi[a1, a1] != 0 or Mi[a1, N_STATES] != 0 for Mi in model.Mi):
        raise InputError("the actuator bandwidth is already a parameter of this model")
    p = RealParam("actuator_bw", 1.0, 1 - z, 1 + z, "ratio", f"actuator first-stage bandwidth +-{100 * z:g} %")
    dA = np.zeros((N_STATES, N_STATES))
    dA[a1, a1] = model.M0[a1, a1]
    dB = np.zeros((N_STATES, model.signals.nu))
    dB[a1, :] = model.M0[a1, N_STATES:]
    unit_dir = _direction(model, dA, dB)
    return model.with_param(p, p.half_range * unit_dir, (p.center - 1.0) * unit_dir)


def add_propulsive_gain(model: AffineModel, pct: float) -> AffineModel:
    """Add a gain 1 +- pct % on Table 2's whole propulsive contribution to A (hddot and thetaddot rows)."""
    _need_plant(model)
    g = _pct(pct, "pct")
    if model.mach is None:
        raise InputError("the model does not know its Mach number")
    P = propulsive_contribution(model.mach, data=model.data)
    p = RealParam(
        "propulsive_gain", 1.0, 1 - g, 1 + g, "ratio", f"gain on the SRGULL propulsive derivatives +-{100 * g:g} %"
    )
    unit_dir = _direction(model, P, np.zeros((N_STATES, model.signals.nu)))
    return model.with_param(p, p.half_range * unit_dir, (p.center - 1.0) * unit_dir)


def uncertain_plant(
    fam,
    mach=None,
    *,
    elastic_frequency_pct=None,
    elastic_damping_pct=None,
    actuator_bandwidth_pct=None,
    propulsive_gain_pct=None,
) -> AffineModel:
    """The affine model of one Mach number: alpha0 from the family, plus the chosen uncertainties.

    Parameters
    ----------
    fam : Family
    mach : float, optional
        Needed when the family holds more than one Mach number.
    elastic_frequency_pct, elastic_damping_pct : float or dict {mode: pct}, optional
        A float applies to all seven modes.
    actuator_bandwidth_pct, propulsive_gain_pct : float, optional

    Examples
    --------
    >>> import robust_hsv as rh
    >>> m = rh.uncertain_plant(rh.family(machs=[6]), elastic_frequency_pct={2: 5})   # doctest: +SKIP
    >>> [p.name for p in m.params]                                                     # doctest: +SKIP
    ['alpha0', 'stiffness_eta2']
    """
    model = affine_from_family(fam, mach)

    def per_mode(spec, what):
        if spec is None:
            return {}
        if isinstance(spec, dict):
            return spec
        return {j: spec for j in range(1, N_MODES + 1)}

    for j, pct in sorted(per_mode(elastic_frequency_pct, "frequency").items()):
        model = add_elastic_frequency(model, j, pct)
    for j, pct in sorted(per_mode(elastic_damping_pct, "damping").items()):
        model = add_elastic_damping(model, j, pct)
    if actuator_bandwidth_pct is not None:
        model = add_actuator_bandwidth(model, actuator_bandwidth_pct)
    if propulsive_gain_pct is not None:
        model = add_propulsive_gain(model, propulsive_gain_pct)
    return model


class _MachMembers(list):
    """Members of one Mach number that answer like a Family (affine_from_family needs the plant data)."""

    def __init__(self, members, data=None):
        super().__init__(members)
        if data is None:
            data = load_plant_data()
            if data.identity != self[0].data_identity:
                raise InputError(
                    "the members come from other plant data than the default: pass the Family itself (or its data=)"
                )
        self.data = data


def _mach_members(members, mach, data):
    sub = [m for m in members if m.mach == float(mach)]
    if not sub:
        raise InputError(f"no member at Mach {mach:g}; the members are at Mach {sorted({m.mach for m in members})}")
    return _MachMembers(sub, data if data is not None else getattr(members, "data", None))


def alpha0_set(members, mach: float, *, data=None) -> AffineModel:
    """The affine model of one Mach number's alpha0 spread (:func:`affine_from_family` on its members).

    ``members`` may be a Family or any sequence of Members; ``data`` their plant data (default the family's
    own, else the repository's).
    """
    return affine_from_family(_mach_members(members, mach, data), float(mach))


def structural_set(members, mach: float, *, frequency_pct, damping_pct, data=None) -> AffineModel:
    """The structural-mode uncertainty of one Mach number: its members' alpha0 spread together with every
    elastic mode's frequency +-``frequency_pct`` and damping +-``damping_pct``, all at once.

    What the validation's structural robust margin is computed over (:class:`~robust_hsv.requirements.Requirements`
    ``structural_frequency_pct`` / ``structural_damping_pct``), and what robust tuning searches for worst
    cases. The damping parameter scales the 2 zeta omega entry of each mode, independently of its frequency
    parameter (so zeta itself spans (1 -+ damping_pct) / (1 +- frequency_pct) of its nominal).

    Parameters
    ----------
    members : Family or sequence of Members
        Those at ``mach`` are used (two alpha0 values at least).
    mach : float
    frequency_pct, damping_pct : float or None
    data : PlantData, optional
        The members' plant data; default the family's own (``members.data``), else the repository's.
    """
    return uncertain_plant(
        _mach_members(members, mach, data),
        float(mach),
        elastic_frequency_pct=frequency_pct,
        elastic_damping_pct=damping_pct,
    )

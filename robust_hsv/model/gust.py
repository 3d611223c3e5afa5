"""The vertical gust: where it enters the plant, and the Dryden filter that makes it (MIL-F-8785C).


The gust input
--------------
The aerodynamic and propulsive forces see the vehicle's velocity relative
to the air. A vertical gust ``w_g`` (up positive) changes the relative
plunge rate from ``hdot`` to ``hdot - w_g`` and so the angle of attack
``alpha = theta - (hdot - w_g) / V`` by ``+w_g / V``; it therefore enters every
acceleration row (hddot, thetaddot, eta_j ddot) through the coefficient that
``hdot`` has there, with the opposite sign::

    b_g = -A[rows hddot..eta7ddot, hdot] * 12      (per ft/s of w_g)

The factor 12 is the unit: ``h`` is in inches, so ``hdot`` in in/s, and
``w_g`` is given **in ft/s** (the unit of the turbulence standards). The
kinematic and actuator rows get nothing. The hdot column already holds the
1/V (it is ``-(alpha derivative) / V`` for the part that comes from alpha),
so no separate V appears.

Cross-check (measured, see NOTES.md): ``b_g`` against ``A[:, theta] / V``
(the alpha derivative read from the theta column): at Mach 10 the rigid rows
agree within 1 % (0.996 hddot, 0.993 thetaddot); at Mach 6 the hdot column is
about 20 % larger than the theta column implies (ratio 1.20 hddot, 1.39
thetaddot, 1.13-1.24 on the elastic rows). The paper does not say why; the
gust uses the hdot column, which is what the relative velocity enters through.

Dryden turbulence
-----------------
MIL-F-8785C's vertical spectrum, ``Phi_w(omega) = sigma^2 L/(pi V) (1 + 3 (L omega/V)^2) / (1 + (L omega/V)^2)^2``
(one-sided, so that its integral over ``omega >= 0`` is ``sigma^2``), is made by the filter ::

    H_w(s) = sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2,     T = L / V,

driven by white noise of unit intensity (``E[n(t) n(t + tau)] = delta(tau)``): the
filter output's variance is exactly ``sigma^2``. Intensity and scale length
default to ``plants/turbulence.toml`` (MIL-F-8785C Fig. 7 at each flight
condition's altitude, L = 1750 ft).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np

from robust_hsv.errors import InputError, PlantDataError
from robust_hsv.model.data import load_plant_data, read_toml, table_number
from robust_hsv.model.layout import N_STATES, RATES, state_index
from robust_hsv.model.plant import output_acceleration_map

__all__ = [
    "GUST_INPUT",
    "NOISE_INPUT",
    "gust_column",
    "gust_plant",
    "Dryden",
    "dryden",
    "TurbulenceData",
    "load_turbulence_data",
]


GUST_INPUT = "w_g"  # vertical gust velocity, ft/s, up positive
NOISE_INPUT = "n_w"  # unit-intensity white noise driving the Dryden filter
FT_TO_IN = 12.0


def gust_column(A) -> np.ndarray:
    """The 21-vector ``b_g`` with ``x' = A x + B u + b_g w_g``, ``w_g`` in ft/s (up positive).

    ``b_g = -12 A[:, hdot]`` on the acceleration rows (hddot, thetaddot, eta_j ddot), zero elsewhere: the forces
    depend on ``hdot - w_g``. See the module docstring.
    """
    A = np.asarray(A, dtype=float)
    if A.shape != (N_STATES, N_STATES):
        raise InputError(f"gust_column needs the 21x21 A of the paper's model, got shape {A.shape}")
    b = np.zeros(N_STATES)
    b[RATES] = -FT_TO_IN * A[RATES, state_index("hdot")]
    return b


def gust_plant(sys: ct.StateSpace, *, data=None) -> ct.StateSpace:
    """The plant with a second input ``w_g`` (ft/s): inputs ``[delta_cmd, w_g]``, the same states and outputs.

    The normal-acceleration outputs ``az_x<x>`` see the gust directly (their D on ``w_g`` is the acceleration
    weights times ``b_g``); every other output only through the states.
    """
    if not isinstance(sys, ct.StateSpace) or sys.nstates != N_STATES or sys.ninputs != 1:
        raise InputError(
            "gust_plant needs one of the workbench's 21-state plants (robust_hsv.plant(...)), "
            f"got {type(sys).__name__} with {getattr(sys, 'nstates', '?')} states"
        )
    bg = gust_column(sys.A)
    J = output_acceleration_map(sys, data=data)
    return ct.ss(
        sys.A,
        np.column_stack([sys.B, bg]),
        sys.C,
        np.column_stack([sys.D, J @ bg]),
        states=list(sys.state_labels),
        inputs=list(sys.input_labels) + [GUST_INPUT],
        outputs=list(sys.output_labels),
        name=f"{sys.name}_gust",
    )


@dataclass(frozen=True)
class Dryden:
    """Dryden vertical turbulence at one flight condition.

    Attributes
    ----------
    sigma_ft_s : float
        RMS vertical gust velocity (ft/s).
    scale_length_ft : float
        L_w (ft).
    velocity_ft_s : float
        Airspeed V (ft/s), relative to the air mass.
    description : str
        Where the numbers came from.
    """

    sigma_ft_s: float
    scale_length_ft: float
    velocity_ft_s: float
    description: str = ""

    def __post_init__(self):
        for k in ("sigma_ft_s", "scale_length_ft", "velocity_ft_s"):
            v = getattr(self, k)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not math.isfinite(v)
                or v < 0
                or (v == 0 and k != "sigma_ft_s")
            ):
                raise InputError(
                    f"Dryden {k} must be a {'non-negative' if k == 'sigma_ft_s' else 'positive'} number, got {v!r}"
                )

    @property
    def time_constant_s(self) -> float:
        """T = L / V (s)."""
        return self.scale_length_ft / self.velocity_ft_s

    def filter(self) -> ct.StateSpace:
        """The shaping filter from unit-intensity white noise ``n_w`` to ``w_g`` (ft/s): strictly proper, 2 states."""
        T = self.time_constant_s
        k = self.sigma_ft_s * math.sqrt(T)
        # (1 + sqrt3 T s) / (1 + T s)^2 = (sqrt3/T s + 1/T^2) / (s^2 + 2/T s + 1/T^2), controllable form
        A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
        B = np.array([[0.0], [1.0]])
        C = k * np.array([[1.0 / T**2, math.sqrt(3.0) / T]])
        return ct.ss(
            A,
            B,
            C,
            np.zeros((1, 1)),
            states=["dryden_1", "dryden_2"],
            inputs=[NOISE_INPUT],
            outputs=[GUST_INPUT],
            name="dryden_w",
        )

    def psd(self, omega) -> np.ndarray:
        """MIL-F-8785C's one-sided vertical PSD (ft^2/s^2 per rad/s) at ``omega`` (rad/s)."""
        om = np.asarray(omega, dtype=float)
        L, V = self.scale_length_ft, self.velocity_ft_s
        x = (L * om / V) ** 2
        return self.sigma_ft_s**2 * L / (math.pi * V) * (1 + 3 * x) / (1 + x) ** 2


@dataclass(frozen=True)
class TurbulenceData:
    """The turbulence defaults: scale length, default probability of exceedance, MIL-F-8785C Fig. 7."""

    path: Path
    scale_length_ft: float
    probability: float
    altitude_ft: tuple
    curves: dict  # probability -> tuple of sigma (ft/s) at altitude_ft

    def sigma(self, altitude_ft: float, probability: float | None = None) -> tuple:
        """(sigma_w in ft/s, how it was read) at ``altitude_ft`` for a probability of exceedance."""
        p = self.probability if probability is None else probability
        match = [q for q in self.curves if math.isclose(q, p, rel_tol=1e-9)]
        if not match:
            raise InputError(
                f"probability of exceedance {p!r} is not a curve of {self.path}; it has {sorted(self.curves)}"
            )
        s = self.curves[match[0]]
        alt = np.array(self.altitude_ft)
        if altitude_ft > alt[-1]:
            return float(s[-1]), (
                f"{self.path.name}: {p:g} curve held at its last altitude "
                f"{alt[-1]:,.0f} ft (asked {altitude_ft:,.0f} ft)"
            )
        return float(np.interp(altitude_ft, alt, s)), f"{self.path.name}: {p:g} curve at {altitude_ft:,.0f} ft"


def load_turbulence_data(data=None) -> TurbulenceData:
    """Read ``turbulence.toml`` beside the plant data's ``plant.toml``; PlantDataError naming the file otherwise."""
    pd = load_plant_data(data)
    path = Path(pd.folder) / "turbulence.toml"
    t = read_toml(path, "turbulence")
    if t.get("schema") != 1:
        raise PlantDataError(path, "turbulence", f"schema = 1 expected, got {t.get('schema')!r}")
    dr = t.get("dryden")
    if not isinstance(dr, dict):
        raise PlantDataError(path, "dryden", "section [dryden] is missing")
    L = table_number(dr, "scale_length_ft", path, "dryden")
    p = table_number(dr, "probability_of_exceedance", path, "dryden")
    it = t.get("intensity")
    if not isinstance(it, dict):
        raise PlantDataError(path, "intensity", "section [intensity] is missing")
    alt = it.get("altitude_ft")
    if (
        not isinstance(alt, list)
        or len(alt) < 2
        or not all(isinstance(a, (int, float)) for a in alt)
        or any(b <= a for a, b in zip(alt, alt[1:]))
    ):
        raise PlantDataError(path, "intensity", f"altitude_ft must be increasing numbers, got {alt!r}")
    curves = {}
    for c in it.get("curve", []):
        q = table_number(c, "probability", path, "intensity.curve")
        s = c.get("sigma_ft_s")
        if (
            not isinstance(s, list)
            or len(s) != len(alt)
            or not all(isinstance(v, (int, float)) for v in s)
            or any(v < 0 for v in s)
        ):
            raise PlantDataError(
                path, "intensity.curve", f"probability {q:g}: sigma_ft_s must be {len(alt)} numbers >= 0, got {s!r}"
            )
        if q in curves:
            raise PlantDataError(path, "intensity.curve", f"probability {q:g} is given twice")
        curves[q] = tuple(float(v) for v in s)
    if L <= 0 or not any(math.isclose(q, p) for q in curves):
        raise PlantDataError(
            path,
            "dryden",
            f"scale_length_ft must be positive and probability_of_exceedance one of "
            f"the curves {sorted(curves)}, got {L}, {p}",
        )
    return TurbulenceData(path, L, p, tuple(float(a) for a in alt), curves)


def dryden(mach, *, sigma_ft_s=None, scale_length_ft=None, probability=None, data=None) -> Dryden:
    """The Dryden model at a flight condition: its altitude and airspeed from the plant data, the rest defaulted.

    ``sigma_ft_s`` and ``scale_length_ft`` override the defaults of ``turbulence.toml``; ``probability`` picks
    another curve of MIL-F-8785C Fig. 7.
    """
    pd = load_plant_data(data)
    fc = pd.condition(mach)
    why = []
    if sigma_ft_s is None or scale_length_ft is None:
        td = load_turbulence_data(pd)
        if sigma_ft_s is None:
            sigma_ft_s, how = td.sigma(fc.altitude_ft, probability)
            why.append(f"sigma_w {sigma_ft_s:g} ft/s ({how})")
        if scale_length_ft is None:
            scale_length_ft = td.scale_length_ft
            why.append(f"L_w {scale_length_ft:g} ft (MIL-F-8785C, above 2000 ft)")
    return Dryden(
        float(sigma_ft_s),
        float(scale_length_ft),
        float(fc.velocity_ft_s),
        f"Mach {fc.mach:g}, {fc.altitude_ft:,.0f} ft, V {fc.velocity_ft_s:g} ft/s; " + "; ".join(why),
    )


# ----------------------------------------------------------------------------- Lyapunov

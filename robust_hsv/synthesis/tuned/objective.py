"""The tuning problem: the worst normalized shortfall over every member and requirement.

Part of :mod:`robust_hsv.synthesis.tuned` (the package docstring says what the method does).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from robust_hsv.errors import InputError
from robust_hsv.synthesis.common import SynthesisInputError
from robust_hsv.synthesis.tuned.spec import OPT_IN_TARGETS, TARGETS, TunedSpec
from robust_hsv.synthesis.tuned.structure import controller_matrices, controller_response
from robust_hsv.analysis.loops import measurement_matrices, closed_loop_A_stack
from robust_hsv.analysis.margins import BrokenLoop, crossing_brackets, frequency_grid
from robust_hsv.model.modes import modal_basis
from robust_hsv.requirements import Requirements, elastic_mode_rule


# ----------------------------------------------------------------------------- the problem


@dataclass
class _Member:
    name: str
    A: np.ndarray
    B: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    w: np.ndarray
    P: np.ndarray  # (n_signals, n_w): the measured signals' response to delta_cmd
    bands: list  # (mode, w0, lo, hi)
    band_of: np.ndarray  # per grid interval: the band index or -1
    H: list = field(default_factory=list)  # per hinf goal: the goal signal's response to delta_cmd on w


def _crossings(w, L):
    """Gain crossings (index, w, |PM| deg, lag to -1 deg) and negative-real-axis crossings (index, w, |GM| dB):
    the brackets of :func:`~robust_hsv.analysis.margins.crossing_brackets`, located by linear interpolation on
    the grid."""
    lm = np.log(np.maximum(np.abs(L), 1e-300))
    i, j = crossing_brackets(L)
    t = lm[i] / (lm[i] - lm[i + 1])
    Lc = L[i] + t * (L[i + 1] - L[i])
    pm = 180.0 - np.degrees(np.abs(np.angle(Lc)))
    lag = np.mod(np.degrees(np.angle(Lc)) + 180.0, 360.0)  # the phase lag a delay must add to reach -1
    gw = w[i] + t * (w[i + 1] - w[i])
    im = L.imag
    u = im[j] / (im[j] - im[j + 1])
    re = L.real[j] + u * (L.real[j + 1] - L.real[j])
    keep = re < 0
    j, u, re = j[keep], u[keep], re[keep]
    gm = np.abs(20 * np.log10(np.maximum(-re, 1e-300)))
    pw = w[j] + u * (w[j + 1] - w[j])
    # zero frequency: L(w_min) on the negative real axis
    if L.real[0] < 0 and abs(L.imag[0]) < 1e-3 * abs(L[0]):
        j = np.concatenate([[0], j])
        gm = np.concatenate([[abs(20 * math.log10(abs(L.real[0])))], gm])
        pw = np.concatenate([[0.0], pw])
    return (i, gw, pm, lag), (j, pw, gm)


@dataclass
class _Point:
    """A plant of the uncertainty set added by robust tuning: held to closed-loop stability with damping."""

    name: str
    A: np.ndarray
    B: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    min_damping: float


def _pole_shortfall(s: np.ndarray, zmin: float) -> float:
    """> 0: a pole short of the damping ``zmin`` (> 1/zmin for an unstable real pole, however slow)."""
    mag = np.abs(s)
    dist = -s.real - zmin * mag
    return float(max(np.max(-dist / (zmin * mag + 1e-12)), -1.0))


class TuningProblem:
    """The tuning objective of a :class:`TunedSpec` over a set of members.

    ``evaluate(values)`` returns every normalized shortfall by member and requirement;
    ``objective(x)`` is the scalar the optimizer sees (x: the free parameters, scaled to [0, 1]).
    Robust tuning adds plants of the uncertainty set (:meth:`add_point`), each held to closed-loop stability
    with a damping of at least its own ``min_damping`` (key ``(name, 'robust_poles')``).
    """

    def __init__(self, members, spec: TunedSpec, requirements=None, *, starts=None):
        self.spec = spec
        self.params = tuple(
            dataclasses.replace(p, start=float(starts[p.name])) if starts and p.name in starts else p
            for p in spec.parameters()
        )
        self.free = [p for p in self.params if not p.fixed]
        req = requirements or Requirements()
        t = {
            f.name: getattr(req, f.name)
            for f in dataclasses.fields(req)
            if f.name in TARGETS and f.name not in OPT_IN_TARGETS
        }
        t.update(spec.targets)
        self.targets = t
        self.members = []
        signals = list(spec.signals())
        ol_min = math.inf
        for m in members:
            try:
                Cy, Dy = measurement_matrices(m.sys, signals)
            except InputError as exc:
                raise SynthesisInputError(f"tuned spec {spec.name!r}: {exc}") from None
            ol = modal_basis(m.sys).table().elastic
            ol_min = min([ol_min] + [p.damping for p in ol])
            band = t["elastic_band"]
            bands = [(p.mode, p.freq_rad_s, (1 - band) * p.freq_rad_s, (1 + band) * p.freq_rad_s) for p in ol]
            loops = [BrokenLoop.from_matrices(m.A, m.B, Cy[k : k + 1], Dy[k : k + 1]) for k in range(len(signals))]
            extra = [np.linspace(lo * 0.95, hi * 1.05, 241) for _, _, lo, hi in bands]
            w = frequency_grid(loops[0], extra=extra, per_decade=60)
            w = w[w >= 1e-4 * min(1.0, w[0] * 1e4)]
            P = np.array([lp(w) for lp in loops])
            mid = np.sqrt(w[:-1] * w[1:])
            bo = np.full(mid.size, -1)
            best = np.full(mid.size, np.inf)
            for b, (_, w0, lo, hi) in enumerate(bands):
                inside = (mid >= lo) & (mid <= hi)
                d = np.abs(np.log(mid / w0))
                take = inside & (d < best)
                bo[take], best[take] = b, d[take]
            H = []
            for g in spec.hinf:
                if g["to"] == "delta_cmd":
                    H.append(np.ones(w.size, dtype=complex))
                    continue
                if g["to"] not in m.sys.output_index:
                    raise SynthesisInputError(
                        f"tuned spec {spec.name!r}: hinf goal signal {g['to']!r} is not an "
                        f"output of {m.name}; outputs: {list(m.sys.output_labels)}"
                    )
                k = m.sys.output_index[g["to"]]
                H.append(BrokenLoop.from_matrices(m.A, m.B, m.sys.C[k : k + 1], m.sys.D[k : k + 1])(w))
            self.members.append(_Member(m.name, m.A, m.B, Cy, Dy, w, P, bands, bo, H))
        if not self.members:
            raise SynthesisInputError(f"tuned spec {spec.name!r}: the design set is empty")
        self.targets.setdefault("min_damping", ol_min)  # default: the open-loop minimum elastic damping
        self._stacks = tuple(np.stack([getattr(m, k) for m in self.members]) for k in ("A", "B", "Cy", "Dy"))
        self.points = []
        self._point_stacks = None
        self.evaluations = 0
        self._cache = None

    def add_point(self, name: str, sys, min_damping: float):
        """Hold the plant ``sys`` (a ``control.StateSpace`` with the spec's signals among its outputs, e.g. a
        point of the structural set) to closed-loop stability with damping ``min_damping`` from now on."""
        try:
            Cy, Dy = measurement_matrices(sys, list(self.spec.signals()))
        except InputError as exc:
            raise SynthesisInputError(f"tuned spec {self.spec.name!r}: robust point {name}: {exc}") from None
        if sys.A.shape != self.members[0].A.shape:
            raise SynthesisInputError(
                f"tuned spec {self.spec.name!r}: robust point {name} has {sys.A.shape[0]} "
                f"states, the members {self.members[0].A.shape[0]}"
            )
        self.points.append(_Point(name, np.asarray(sys.A), np.asarray(sys.B), Cy, Dy, float(min_damping)))
        self._point_stacks = tuple(np.stack([getattr(m, k) for m in self.points]) for k in ("A", "B", "Cy", "Dy"))
        self._cache = None

    # ------------------------------------------------------------------ parameters
    def values(self, x=None) -> dict:
        """Parameter name -> value; ``x`` the free parameters scaled to [0, 1] (default: the start)."""
        out = {p.name: p.start for p in self.params}
        if x is not None:
            for p, xi in zip(self.free, np.clip(np.asarray(x, dtype=float), 0.0, 1.0)):
                out[p.name] = (
                    math.exp(math.log(p.lo) + xi * math.log(p.hi / p.lo)) if p.log else p.lo + xi * (p.hi - p.lo)
                )
        return out

    def x_of(self, values: dict) -> np.ndarray:
        out = []
        for p in self.free:
            v = values[p.name]
            out.append(math.log(v / p.lo) / math.log(p.hi / p.lo) if p.log else (v - p.lo) / (p.hi - p.lo))
        return np.array(out)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, values: dict, *, exact: bool = True) -> dict:
        """Every normalized shortfall ``(required - achieved)/required``, keyed ``(member, requirement)``.

        With ``exact`` (default), also the eigenvalue cross-check of the exact margins: the loop scaled by
        +-``exact_gain_margin_db`` and rotated by +-``exact_phase_margin_deg`` must stay stable
        (``exact_up``, ``exact_down``, ``exact_lead``, ``exact_lag``: -1 when stable, 0.01 plus the spectral
        abscissa when not -- a flag that keeps a design whose grid margins look met from counting as met;
        the grid terms are what the optimizer follows).
        """
        t = self.targets
        out = {}
        zmin = t["min_damping"]
        K = controller_matrices(self.spec, values)[:4]
        lam = np.linalg.eigvals(self.closed_loops(values, K=K))
        for k, m in enumerate(self.members):
            out[(m.name, "poles")] = _pole_shortfall(lam[k], zmin)
        if self.points:
            lam_p = np.linalg.eigvals(self.closed_loops(values, K=K, points=True))
            for k, pt in enumerate(self.points):
                out[(pt.name, "robust_poles")] = _pole_shortfall(lam_p[k], pt.min_damping)
        if exact:
            gu = 10 ** (t["exact_gain_margin_db"] / 20)
            rot = np.exp(1j * np.radians(t["exact_phase_margin_deg"]))
            for key, c in (("exact_up", gu), ("exact_down", 1 / gu), ("exact_lead", rot), ("exact_lag", np.conj(rot))):
                a = np.linalg.eigvals(self.closed_loops(values, c, K=K)).real.max(axis=1)
                for k, m in enumerate(self.members):
                    out[(m.name, key)] = 0.01 + float(a[k]) if a[k] >= 0 else -1.0
        for m in self.members:
            self._margins(m, values, out)
        self.evaluations += 1
        return out

    def _margins(self, m: _Member, values, out):
        t = self.targets
        L = -np.sum(controller_response(self.spec, values, 1j * m.w) * m.P, axis=0)
        (gi, gw, pm, lag), (pj, pw, gm) = _crossings(m.w, L)
        gband = m.band_of[gi]  # crossing indices are grid intervals
        pband = np.where(pw == 0, -1, m.band_of[pj])  # the zero-frequency crossing is rigid
        rg, rp = t["rigid_gain_margin_db"], t["rigid_phase_margin_deg"]
        eg, ep = t["exact_gain_margin_db"], t["exact_phase_margin_deg"]
        cap = lambda v: float(max(v, -1.0))  # noqa: E731  (a met margin counts up to 100 % surplus)
        r_gm = gm[pband < 0]
        r_pm = pm[gband < 0]
        out[(m.name, "rigid_gm")] = cap(np.max((rg - r_gm) / rg, initial=-1.0))
        out[(m.name, "rigid_pm")] = cap(np.max((rp - r_pm) / rp, initial=-1.0))
        out[(m.name, "exact_gm")] = cap(np.max((eg - gm) / eg, initial=-1.0))
        out[(m.name, "exact_pm")] = cap(np.max((ep - pm) / ep, initial=-1.0))
        if "disk_gain_margin_db" in t:  # the balanced disk margin alpha, as the validation's disk_margin
            g = 10 ** (t["disk_gain_margin_db"] / 20)
            a_req = 2 * (g - 1) / (g + 1)
            alpha = float(np.min(2 * np.abs(1 + L) / np.maximum(np.abs(1 - L), 1e-300)))
            out[(m.name, "disk")] = cap((a_req - alpha) / a_req)
        if "delay_margin_s" in t:  # every gain crossing: the delay whose phase lag takes it to -1
            td = t["delay_margin_s"]
            dm = np.radians(lag[gw > 0]) / gw[gw > 0]
            out[(m.name, "delay")] = cap(np.max((td - dm) / td, initial=-1.0))
        G8, P60 = t["elastic_gain_stabilization_db"], t["elastic_phase_margin_deg"]
        mag_db = 20 * np.log10(np.maximum(np.abs(L), 1e-300))
        for b, (j, _w0, lo, hi) in enumerate(m.bands):
            inb = (m.w >= lo) & (m.w <= hi)
            pk = float(mag_db[inb].max()) if inb.any() else -np.inf
            _, short, _ = elastic_mode_rule(
                pk, pm[gband == b], gm[pband == b], gain_stabilization_db=G8, phase_margin_deg=P60, gain_margin_db=rg
            )
            out[(m.name, f"mode{j}")] = cap(short)
        for i, (g, H) in enumerate(zip(self.spec.hinf, m.H), 1):
            out[(m.name, f"hinf{i}")] = cap((self.hinf_peak(g, m.w, H, L) - g["max"]) / g["max"])

    @staticmethod
    def hinf_peak(goal, w, H, L) -> float:
        """``weight * max |H / (1 + L)|`` over the grid (in the goal's band): the closed loop from d_cmd."""
        T = np.abs(H / (1.0 + L))
        band = goal.get("band_rad_s")
        if band is not None:
            T = T[(w >= band[0]) & (w <= band[1])]
        return float(goal.get("weight", 1.0) * (T.max() if T.size else 0.0))

    def hinf_peaks(self, values: dict) -> list:
        """Per goal: (worst grid peak over the members, that member's name)."""
        out = []
        for i, g in enumerate(self.spec.hinf):
            best = (-np.inf, "")
            for m in self.members:
                L = -np.sum(controller_response(self.spec, values, 1j * m.w) * m.P, axis=0)
                pk = self.hinf_peak(g, m.w, m.H[i], L)
                if pk > best[0]:
                    best = (pk, m.name)
            out.append(best)
        return out

    def closed_loops(self, values: dict, c=1.0, *, K=None, points: bool = False) -> np.ndarray:
        """The closed-loop matrices of every member (``points``: of every plant robust tuning added instead) with
        the loop gain scaled by ``c`` (real or complex).

        ``K``: the controller's ``(A, B, C, D)`` if already built from ``values``."""
        A, B, C, D = K if K is not None else controller_matrices(self.spec, values)[:4]
        st = self._point_stacks if points else self._stacks
        return closed_loop_A_stack(st[0], st[1], st[2], st[3], _Matrices(A, B, c * C, c * D))

    def abscissae(self, values: dict) -> dict:
        """Member name -> spectral abscissa of its closed loop (eigenvalues; 1/s)."""
        lam = np.linalg.eigvals(self.closed_loops(values))
        return {m.name: float(lam[k].real.max()) for k, m in enumerate(self.members)}

    def shortfalls(self, x) -> np.ndarray:
        """The shortfalls at ``x`` (free parameters scaled to [0, 1]) as a vector, grid terms and poles only; a
        positive shortfall times the spec's ``weights`` of its requirement (what the optimizer sees; the
        diagnostics report them unweighted)."""
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if self._cache is None or self._cache[0] != key:
            out = self.evaluate(self.values(x), exact=False)
            w = self.spec.weights
            self._cache = (key, np.array([v * w.get(req, 1.0) if v > 0 else v for (_, req), v in out.items()]))
        return self._cache[1]

    def objective(self, x) -> float:
        """The worst shortfall plus a tenth of the mean positive shortfall (what Nelder-Mead and DE minimize)."""
        s = self.shortfalls(x)
        return float(s.max() + 0.1 * np.mean(np.maximum(s, 0.0)))


@dataclass
class _Matrices:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

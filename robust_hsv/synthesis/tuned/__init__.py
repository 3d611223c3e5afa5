"""Fixed-structure multi-model tuning (``method = "tuned"``): one controller of named structure for every member.

The controller (SISO output ``delta_cmd``) is fed by pitch attitude and rate
gyros at one fuselage station, or at two stations blended, and optionally by
the normal accelerometer at the (last) station and the wing position
transducer (``k_az``, ``k_wing``)::

    theta_b = (1 - b_theta) theta_x1 + b_theta theta_x2        (same for q with b_q)
    e       = k (k_theta theta_b + k_q q_b + k_i integral(theta_b) + k_az az_x + k_wing wing_pos)
    delta_cmd = F_1(s) F_2(s) ... F_n(s) S(s) e

with stages ``F_i`` of four kinds (every one unit gain at zero frequency):

- ``lead_lag``: ``(s/zero + 1) / (s/pole + 1)`` (lead if zero < pole; a lag or a
  low-frequency boost if zero > pole);
- ``rolloff``: ``freq^2 / (s^2 + 2 damping freq s + freq^2)``;
- ``notch``: ``(s^2 + 2 depth width freq s + freq^2) / (s^2 + 2 width freq s + freq^2)``
  (depth 0: a full notch, 1: no notch);
- ``biquad``: ``(s^2/zf^2 + 2 zd s/zf + 1) / (s^2/pf^2 + 2 pd s/pf + 1)``;

and ``S(s)`` the declared sensor and computation model, fixed during tuning:
a second-order sensor ``(2 pi f)^2 / (s^2 + 2 zeta (2 pi f) s + (2 pi f)^2)``
common to every measured signal (an LTI filter common to all channels
commutes with the blend, so applying it once after the blend is exact), and
a pure delay as a Pade approximation. They are part of the controller the
design returns (states named ``sensor_*`` and ``delay_*``), so validation
sees them.

Every tunable value is named (``k_theta``, ``b_q``, ``stage2.freq`` ...) and
declared ``[start, lower, upper]``; a single number fixes it. Frequencies
(rad/s) and dampings are searched on a log scale, gains and blend weights on a
linear one.

What is minimized is the worst case, over every member and every requirement
of :class:`~robust_hsv.validation.Requirements` (the same thresholds the
validation applies; the spec's ``targets`` may override them for tuning), of
the normalized shortfall ``(required - achieved) / required`` (negative
when met, so the optimizer then widens the smallest margin):

- closed-loop poles (eigenvalues of the stacked closed loops): every pole
  stable with damping at least ``min_damping`` (default: the open-loop
  minimum elastic damping of the members);
- every crossing outside the elastic bands: ``rigid_gain_margin_db`` /
  ``rigid_phase_margin_deg``;
- every elastic mode: gain-stabilized (peak ``|L|`` in its band), or
  phase-stabilized (phase margin of its gain crossings and gain margin of its
  real-axis crossings), or inside the bandwidth -- the better of the options,
  the rule of :func:`robust_hsv.validation.margins.judge_loop`;
- the exact margins: every crossing at least ``exact_gain_margin_db`` /
  ``exact_phase_margin_deg``, and (eigenvalues again) the loop scaled by
  +-exact_gain_margin_db and rotated by +-exact_phase_margin_deg still stable --
  so a margin the frequency grid might miss still counts.

The loop ``L = -K G`` is evaluated from each member's plant frequency response,
computed once on a grid that reaches two decades below the slowest plant pole
and is dense across every elastic band; the controller's own response is a
product of its stages. The optimizer (``optimizer``): by default SLSQP on the
epigraph of the worst case (minimize t subject to every shortfall <= t;
forward-difference gradients), from the spec's start and ``starts - 1`` seeded
random starts; or Nelder-Mead on the worst shortfall; or differential
evolution then SLSQP. Measured on the 14-parameter reference structure
(``designs/tuned_blend.toml``, NOTES.md): 10 SLSQP starts reached a worst
shortfall of 0.28 in 132 s, differential evolution with 20,000 evaluations
0.33 in 175 s, Nelder-Mead 1.3 after 12,000. The result is then validated
like any other design. Deterministic for a given seed.

This is what MATLAB's ``systune`` does with soft goals (worst case over a
model array, nonsmooth local optimization from several starts); the
differences: the goals here are the validation's own margin rule rather than
loop-shape or sigma goals, and the gradients are finite differences (systune
uses nonsmooth gradient-based bundle steps). A hinfstruct-style goal on a
closed-loop channel (``hinf``: the peak of ``w |T(jw)|`` from a disturbance at
the actuator command to any plant output, or the input sensitivity) joins
the worst case; it is evaluated on the same grid and checked after tuning
against the exact H-infinity norm (measured: the grid peak within 0.01 % of
ab13dd's norm on the tests' cases).
"""

from __future__ import annotations

from robust_hsv.synthesis.registry import register_method
from robust_hsv.synthesis.tuned.spec import Parameter, SENSOR_KINDS, STAGE_KINDS, TunedSpec
from robust_hsv.synthesis.tuned.structure import controller_from_values, controller_matrices, controller_response
from robust_hsv.synthesis.tuned.objective import TuningProblem
from robust_hsv.synthesis.tuned.designer import design_tuned
from robust_hsv.synthesis.tuned.sweep import StationSweep, station_sweep

__all__ = [
    "TunedSpec",
    "TuningProblem",
    "Parameter",
    "design_tuned",
    "STAGE_KINDS",
    "SENSOR_KINDS",
    "controller_from_values",
    "controller_matrices",
    "controller_response",
    "StationSweep",
    "station_sweep",
]

register_method(
    "tuned",
    TunedSpec,
    design_tuned,
    summary="fixed-structure controller from gyros, tuned over every member (multi-model)",
)

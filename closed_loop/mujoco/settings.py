r"""MuJoCo's soft-constraint parameters of the loop closures, in one frozen record.

MuJoCo enforces an equality constraint of residual :math:`r` as a damped spring in
constraint space (MuJoCo documentation, "Solver parameters"): the reference
acceleration is :math:`a_{ref} = -b\,\dot r - k\,r` with, for ``solref = (tc, zeta)``,

.. math::  b = \frac{2}{d_{max}\, t_c}, \qquad k = \frac{d(r)}{d_{max}^2\, t_c^2\, \zeta^2},

and the impedance :math:`d(r) \in [d_{min}, d_{max}]` (``solimp = (dmin, dmax, width,
midpoint, power)``) mixes the unconstrained and the fully constrained acceleration:
:math:`d \to 1` is a hard constraint. MuJoCo's defaults are ``solref = (0.02 s, 1)``,
``solimp = (0.9, 0.95, 0.001 m, 0.5, 2)``. Unless MuJoCo's ``refsafe`` flag is disabled,
``tc`` is raised to twice the time step.

:data:`DEFAULT` is MuJoCo's default; :data:`HARDENED` (tc = 2e-4 s, dmin = dmax = 0.9999)
is the documented setting for replays (drift ~ (1 - dmax)(tc zeta)^2, see
:mod:`.simulate`). ``solver_tolerance`` and ``solver_iterations`` are MuJoCo's
``opt.tolerance`` / ``opt.iterations`` of the Newton constraint solver.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from closed_loop.errors import shown
from closed_loop.mujoco.errors import MujocoError


@dataclass(frozen=True)
class ConstraintSettings:
    """solref (timeconst s, dampratio) and solimp (dmin, dmax, width m, midpoint, power) of every closure."""

    timeconst: float = 0.02
    dampratio: float = 1.0
    dmin: float = 0.9
    dmax: float = 0.95
    width: float = 0.001
    midpoint: float = 0.5
    power: float = 2.0
    solver_tolerance: float = 1e-12
    solver_iterations: int = 100

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise MujocoError(f"constraint setting {name} must be a finite number, got {shown(value)}")
        if self.timeconst <= 0.0 or self.dampratio <= 0.0 or self.width <= 0.0:
            raise MujocoError("constraint settings timeconst, dampratio and width must be > 0")
        if not (0.0 < self.dmin < 1.0 and 0.0 < self.dmax < 1.0):
            raise MujocoError(f"constraint settings dmin, dmax must lie in (0, 1), got {self.dmin}, {self.dmax}")
        if not (0.0 < self.midpoint < 1.0) or self.power < 1.0:
            raise MujocoError("constraint settings: midpoint must lie in (0, 1) and power be >= 1")
        if self.solver_iterations < 1 or self.solver_tolerance < 0.0:
            raise MujocoError("constraint settings: solver_iterations >= 1 and solver_tolerance >= 0 required")

    @property
    def solref(self) -> tuple[float, float]:
        return (self.timeconst, self.dampratio)

    @property
    def solimp(self) -> tuple[float, float, float, float, float]:
        return (self.dmin, self.dmax, self.width, self.midpoint, self.power)


#: MuJoCo's default soft constraints.
DEFAULT = ConstraintSettings()
#: The documented hardened setting of replays (:func:`closed_loop.mujoco.simulate.replay`).
HARDENED = ConstraintSettings(timeconst=2e-4, dmin=0.9999, dmax=0.9999)

r"""The paper's validation run (Sec. 3.2) through the closed form and one reference engine, computed once per parameter set.

:func:`validation_run` samples the trajectory of Eqs. (52)-(54) (4 s, 1 ms), and
evaluates on it the closed-form model (forces split as in Eq. 47 into inertial,
Coriolis/centrifugal, gravity and stiffness parts, :func:`pps3_pin.closed_form.dynamics.force_terms`)
and the reference model (default: the constrained Pinocchio tree) with the harness
of :mod:`comparisons.crosscheck.harness` (forces, poses, passive joints, mass matrices).
Results are cached, so that several report sections can share one run.

The paper's reported values are collected in :data:`PAPER` (Sec. 3.2, 4.2, 5).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pps3_pin.closed_form import dynamics
from pps3_pin.mechanism import kinematics, passive, workspace
from pps3_pin.engines.registry import get_model
from pps3_pin.mechanism.params import Params
from pps3_pin.mechanism.trajectory import Trajectory, paper_trajectory

from comparisons.crosscheck.harness import FORCES, QUANTITIES, Comparison, compare, statistics
from comparisons.crosscheck.samplers import SampleSet

#: Numbers the paper reports (its model against SOLIDWORKS; Fig. 11's sweep).
PAPER = {
    "mae_N": (7.7003e-4, 7.6048e-4, 8.3248e-4),
    "max_abs_force_N": {0.0: 21.95, 20e3: 24.57},
    "sweep_N_per_m": (0.0, 5e3, 10e3, 15e3, 20e3),
    "frequency_ratio_FK_to_qp": 0.5,
}


@dataclass(frozen=True)
class ValidationRun:
    """Everything the paper's Figures 6-10 and 12-14 show, for one parameter set (SI units)."""

    params: Params
    trajectory: Trajectory
    P: np.ndarray  #: platform position (n, 3), m, closed form (Eq. 5, with the parasitic motion)
    qp: np.ndarray  #: passive joints (n, 3), m, closed form (Eqs. 15-17)
    terms: dynamics.ForceTerms  #: closed-form parts of tau (Eq. 47), N
    tau: np.ndarray  #: closed-form active forces (n, 3), N
    tau_ref: np.ndarray  #: reference model's active forces (n, 3), N
    reference: str  #: name of the reference model
    comparison: Comparison  #: harness result, reference - closed form
    seconds: dict[str, float]  #: wall time of each model on the trajectory

    @property
    def t(self) -> np.ndarray:
        return self.trajectory.t

    @property
    def error(self) -> np.ndarray:
        """Force difference reference - closed form (n, 3), N."""
        return self.tau_ref - self.tau


def trajectory_samples(tr: Trajectory) -> SampleSet:
    """The trajectory as a harness sample set (family ``paper trajectory``)."""
    return SampleSet(tr.qa, tr.dqa, tr.ddqa, np.full(len(tr.t), "paper trajectory"))


@lru_cache(maxsize=8)
def validation_run(params: Params, reference: str = "pinocchio") -> ValidationRun:
    """Closed-form and ``reference`` model on the paper trajectory for ``params`` (cached)."""
    tr = paper_trajectory(params)
    workspace.check_workspace(tr.qa, params, what="trajectory sample")
    start = time.perf_counter()
    tau = dynamics.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params)
    t_cf = time.perf_counter() - start
    terms = dynamics.force_terms(tr.qa, tr.dqa, tr.ddqa, params)
    ref = get_model(reference, params)
    start = time.perf_counter()
    tau_ref = np.asarray(ref.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa), dtype=float)
    t_ref = time.perf_counter() - start
    comparison = compare(get_model("closed-form", params), ref, trajectory_samples(tr),
                         quantities=QUANTITIES[1:], names=("closed-form", reference))
    forces = statistics(QUANTITIES[0], tau, tau_ref)
    comparison = dataclasses.replace(comparison, stats={FORCES: forces, **comparison.stats})
    return ValidationRun(
        params=params,
        trajectory=tr,
        P=kinematics.platform_pose(tr.qa, params)[1],
        qp=passive.passive_joints(tr.qa, params),
        terms=terms,
        tau=tau,
        tau_ref=tau_ref,
        reference=reference,
        comparison=comparison,
        seconds={"closed-form": t_cf, reference: t_ref},
    )


def trajectory_forces(params: Params) -> np.ndarray:
    """Closed-form active forces (n, 3), N, on the paper trajectory for ``params``."""
    tr = paper_trajectory(params)
    return dynamics.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params)

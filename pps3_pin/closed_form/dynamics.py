r"""Closed-form dynamics in the three active joints (Zhu et al. 2023, Eqs. 37-51).

The quasi-coordinates :math:`q=(q_a, q_p(q_a))` depend on the active joints only
(:mod:`pps3_pin.mechanism.passive`), so (Eqs. 37-42)

.. math::
    \dot q = J_{qa}\dot q_a,\quad J_{qa} = \begin{pmatrix}E_3\\J_{qa2p}\end{pmatrix},\qquad
    \ddot q = J_{qa}\ddot q_a + \dot J_{qa}\dot q_a,\quad
    \dot J_{qa} = \begin{pmatrix}0\\\dot J_{qa2p}\end{pmatrix}.

Virtual work (Eqs. 44-46), :math:`\tau_a = J_{qa}^\top\tau`, reduces Eq. (32) to
Eq. (47), :math:`\tilde M\ddot q_a + \tilde C\dot q_a + \tilde N = \tau_a`, with

.. math::
    \tilde M = J_{qa}^\top M J_{qa},\quad
    \tilde C = J_{qa}^\top M\dot J_{qa} + J_{qa}^\top C J_{qa},\quad
    \tilde N = J_{qa}^\top N,\quad \tilde N_K = J_{qa2p}^\top(k_{s4}q_4, k_{s5}q_5, k_{s6}q_6)^\top
    \quad\text{(Eqs. 48-51)}.

:func:`paper_inverse_dynamics` evaluates Eq. (47) along this route, the readable
reference that the tests hold the fused kernel (:mod:`pps3_pin.closed_form.kernel`) to.
``inverse_dynamics``, ``forward_dynamics`` and :func:`force_terms` (the
inertial :math:`\tilde M\ddot q_a`, Coriolis/centrifugal :math:`\tilde C\dot q_a`, gravity
:math:`\tilde N_G` and stiffness :math:`\tilde N_K` parts) are the kernel's, evaluated on the back end of
:mod:`pps3_pin.closed_form.backends`.

Forces are in N, along +z for each actuator. Inputs are batches ``(..., 3)``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from pps3_pin.closed_form import backends
from pps3_pin.closed_form.kernel import ForceTerms
from pps3_pin.mechanism.params import Params, resolve
from pps3_pin.mechanism.passive import passive_jacobian, passive_jacobian_dot, passive_joints
from pps3_pin.closed_form.quasi import QuasiModel


@lru_cache(maxsize=32)
def quasi_model(params: Params) -> QuasiModel:
    """The (cached) :class:`~pps3_pin.closed_form.quasi.QuasiModel` of a parameter set."""
    return QuasiModel(params)


def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", A, x)


def quasi_coordinates(qa: np.ndarray, params: Params | None = None) -> np.ndarray:
    """:math:`q = (q_a, q_p(q_a))`, Eq. (18), (..., 6) in m."""
    qa = np.asarray(qa, dtype=float)
    return np.concatenate([qa, passive_joints(qa, params)], axis=-1)


def quasi_jacobian(qa: np.ndarray, params: Params | None = None) -> np.ndarray:
    """:math:`J_{qa}`, Eq. (38), (..., 6, 3)."""
    J = passive_jacobian(qa, params)
    return np.concatenate([np.broadcast_to(np.eye(3), J.shape), J], axis=-2)


def quasi_jacobian_dot(qa: np.ndarray, dqa: np.ndarray, params: Params | None = None) -> np.ndarray:
    r""":math:`\dot J_{qa}`, Eqs. (41)-(42), (..., 6, 3)."""
    Jd = passive_jacobian_dot(qa, dqa, params)
    return np.concatenate([np.zeros_like(Jd), Jd], axis=-2)


def reduced_mass_matrix(qa: np.ndarray, params: Params | None = None) -> np.ndarray:
    r""":math:`\tilde M(q_a) = J_{qa}^\top M J_{qa}`, Eq. (48), (..., 3, 3), kg."""
    p = resolve(params)
    J = quasi_jacobian(qa, p)
    return np.swapaxes(J, -1, -2) @ quasi_model(p).quasi_mass_matrix(quasi_coordinates(qa, p)) @ J


def reduced_coriolis_matrix(qa: np.ndarray, dqa: np.ndarray, params: Params | None = None) -> np.ndarray:
    r""":math:`\tilde C(q_a,\dot q_a) = J_{qa}^\top M\dot J_{qa} + J_{qa}^\top C J_{qa}`, Eq. (49), (..., 3, 3)."""
    p = resolve(params)
    qm = quasi_model(p)
    q = quasi_coordinates(qa, p)
    J = quasi_jacobian(qa, p)
    dq = _mv(J, np.asarray(dqa, dtype=float))
    JT = np.swapaxes(J, -1, -2)
    return JT @ qm.quasi_mass_matrix(q) @ quasi_jacobian_dot(qa, dqa, p) + JT @ qm.coriolis_matrix(q, dq) @ J


def reduced_gravity(qa: np.ndarray, params: Params | None = None) -> np.ndarray:
    r""":math:`\tilde N_G = J_{qa}^\top N_G`, gravity part of Eq. (50), (..., 3), N."""
    p = resolve(params)
    J = quasi_jacobian(qa, p)
    return _mv(np.swapaxes(J, -1, -2), quasi_model(p).gravity_vector(np.zeros(J.shape[:-2] + (6,))))


def reduced_stiffness(qa: np.ndarray, params: Params | None = None) -> np.ndarray:
    r""":math:`\tilde N_K = J_{qa2p}^\top(k_{s}\,q_p)`, Eq. (51), (..., 3), N."""
    p = resolve(params)
    return _mv(np.swapaxes(passive_jacobian(qa, p), -1, -2), p.stiffness * passive_joints(qa, p))


def reduced_potential_forces(qa: np.ndarray, params: Params | None = None) -> np.ndarray:
    r""":math:`\tilde N = \tilde N_G + \tilde N_K`, Eq. (50), (..., 3), N."""
    return reduced_gravity(qa, params) + reduced_stiffness(qa, params)


def paper_inverse_dynamics(
    qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray, params: Params | None = None
) -> np.ndarray:
    r""":math:`\tau_a = \tilde M\ddot q_a + \tilde C\dot q_a + \tilde N` (Eq. 47) by Eqs. (48)-(51), (..., 3), N.

    The paper's route (6x6 matrices of Eqs. 32-36 reduced by :math:`J_{qa}`), for reference and tests.
    """
    p = resolve(params)
    M, C = reduced_mass_matrix(qa, p), reduced_coriolis_matrix(qa, dqa, p)
    return _mv(M, np.asarray(ddqa, dtype=float)) + _mv(C, np.asarray(dqa, dtype=float)) + reduced_potential_forces(qa, p)


def force_terms(
    qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray, params: Params | None = None
) -> ForceTerms:
    """Inertial, Coriolis/centrifugal, gravity and stiffness parts of the active forces (Eq. 47), N,
    from the kernel (:func:`pps3_pin.closed_form.backends.force_terms`)."""
    return backends.force_terms(qa, dqa, ddqa, resolve(params))


#: the kernel's functions that this module shows as its own (:func:`__getattr__`)
_KERNEL_FUNCTIONS = ("inverse_dynamics", "forward_dynamics")


def __getattr__(name: str):
    """``inverse_dynamics`` and ``forward_dynamics``: active forces (Eq. 47) and their solution for the
    accelerations, the kernel's own functions (:func:`pps3_pin.closed_form.backends.inverse_dynamics` and
    :func:`~pps3_pin.closed_form.backends.forward_dynamics`; ``params`` None is the paper's) with no wrapper in
    between, the shortest path for one sample. Looked up on first use (which chooses the kernel's back end,
    :func:`pps3_pin.closed_form.backends.select_backend`), then kept here, and this hook removed (CPython
    does not specialize the attribute look-ups of a module that has a ``__getattr__``)."""
    if name not in _KERNEL_FUNCTIONS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    space = globals()
    for key in _KERNEL_FUNCTIONS:
        space.setdefault(key, getattr(backends, key))
    space.pop("__getattr__", None)
    return space[name]


def __dir__() -> list[str]:
    return sorted({*globals(), *_KERNEL_FUNCTIONS})

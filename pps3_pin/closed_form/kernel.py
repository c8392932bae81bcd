r"""Fused, component-wise evaluation of the closed-form dynamics (Eq. 47) for speed.

:mod:`pps3_pin.closed_form.dynamics` follows the paper's route term by term (6x6 quasi-
coordinate matrices reduced by :math:`J_{qa}`). This module evaluates the *same*
:math:`\tau_a = \tilde M\ddot q_a + \tilde C\dot q_a + \tilde N` and
:math:`\tilde M` with a few hundred scalar operations per sample, using the
virtual-work form of Eqs. (44)-(46) with each body's Newton-Euler wrench:

.. math::
    \tau_a = A^\top f,\qquad \nu = (\dot u_x, \dot u_y, \dot M_z) = A\dot q_a \;(\text{Eqs. 7-9}),

.. math::
    f_m = F\cdot\partial_{\dot\nu_m}\dot P + \Omega_m\cdot(T + \rho\times F)
          + \sum_i \big(m_{p,i}(\ddot q_{pi} - g^\top e_i) + k_{s,i}q_{pi}\big)\partial_{u_m}q_{pi}
    \quad(m = x, y),\qquad f_z = F_z,

plus the sliders' :math:`(m_{a,i}+m_{p,i})(\ddot q_{ai} - g_z)` on each
actuator. Here :math:`z = (u_x,u_y,u_z)` is the platform normal,
:math:`\omega = z\times\dot z + \kappa z` with
:math:`\kappa = -c\,(u_x\dot u_y - u_y\dot u_x)` (zero torsion),
:math:`\alpha = z\times\ddot z + \dot\kappa z + \kappa\dot z`,
:math:`\rho = R\,c_7`, :math:`F = m_7(\ddot P + \alpha\times\rho + \omega\times(\omega\times\rho) - g)`,
:math:`T = \mathcal I_7\alpha + \omega\times\mathcal I_7\omega` (evaluated in frame M),
:math:`\Omega_m = \partial\omega/\partial\dot u_m`, and the passive joints are
:math:`q_{pi} = r\,c\,u^\top P_iu` (:mod:`pps3_pin.mechanism.passive`).

Every function here takes components (floats, equally shaped arrays or symbolic
objects) and uses only ``+ - * /``, unary minus, the ``sqrt`` it is given and
attribute/tuple access, with no control flow that depends on the values, so one code
path serves a single sample (Python floats, microseconds), a batch (numpy arrays, a
fraction of a microsecond per sample) and code generation. The public scalar entry
points are :func:`inverse_dynamics_scalar`, :func:`forward_dynamics_scalar` and
:func:`mass_matrix_scalar` over :func:`constants`; :func:`evaluate` runs one of them on (..., 3) numpy
arrays (broadcast, chunked; a single sample in Python floats). This module is the maths alone: pure
functions of their arguments (the caches of :func:`constants` and :func:`switched` memoize them), no state
and no work at import. The batched functions of Eq. 47 that users call,
:func:`~pps3_pin.closed_form.backends.inverse_dynamics`, ``forward_dynamics``, ``mass_matrix`` and
``force_terms`` (also :mod:`pps3_pin.closed_form.dynamics`'s), live in :mod:`pps3_pin.closed_form.backends`,
which chooses, on first use or when asked, whether they run :func:`evaluate` or the C extension compiled
from this module's trace (:mod:`pps3_pin.codegen.native`; bitwise the same numbers). The geometry
(:math:`A`, :math:`c(s)`, :math:`R`, :math:`P_i`) comes from :mod:`pps3_pin.mechanism.geometry`.
Tests hold the kernel to the paper's route (:func:`pps3_pin.closed_form.dynamics.paper_inverse_dynamics`),
to an independent Newton-Euler derivation and to Pinocchio. Inputs are expected inside
the workspace (:func:`pps3_pin.mechanism.workspace.check_workspace`); out of reach
(:math:`|u| \ge 1`) both paths give NaN.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from pps3_pin.mechanism.geometry import (
    leg_directions,
    passive_forms,
    pose_coefficients,
    quadratic_forms,
    rotation_entries,
    tilt,
    tilt_terms,
)
from pps3_pin.mechanism.params import Params

CHUNK = 8192  #: samples per chunk in batch calls (bounded memory, fits the 1 MiB L2 cache)


class KernelConstants(NamedTuple):
    """The parameters as plain Python floats (numpy scalars would make the float path several times slower)."""

    r: float  #: circumcircle radius, m
    ka: float  #: 1/(sqrt(3) r), 1/m (A of Eqs. 7-9)
    kb: float  #: 1/(3 r), 1/m
    m_slider: tuple  #: m_active + m_passive per leg, kg (vertical motion)
    m_passive: tuple  #: passive slider masses, kg
    m_platform: float  #: kg
    inertia: tuple  #: platform inertia at its COM in frame M, 3 rows, kg m^2
    com: tuple  #: platform COM in frame M, m
    stiffness: tuple  #: flexure stiffnesses, N/m
    gravity: tuple  #: gravity vector in frame B, m/s^2
    gravity_legs: tuple  #: g . e_i per leg, m/s^2


@lru_cache(maxsize=32)
def constants(params: Params) -> KernelConstants:
    """The :class:`KernelConstants` of a parameter set (cached)."""
    p = params
    ka, kb = pose_coefficients(float(p.r))
    return KernelConstants(
        float(p.r), ka, kb,
        tuple((p.m_active + p.m_passive).tolist()), tuple(p.m_passive.tolist()), float(p.m_platform),
        tuple(map(tuple, p.inertia_platform.tolist())), tuple(p.com_platform.tolist()),
        tuple(p.stiffness.tolist()), tuple(p.gravity.tolist()), tuple((leg_directions() @ p.gravity).tolist()),
    )


@lru_cache(maxsize=64)
def switched(K: KernelConstants, *, gravity: bool = True, springs: bool = True) -> KernelConstants:
    """``K`` with gravity and/or the flexure springs switched off (zero), for :func:`force_terms`."""
    zero = (0.0, 0.0, 0.0)
    if not gravity:
        K = K._replace(gravity=zero, gravity_legs=zero)
    if not springs:
        K = K._replace(stiffness=zero)
    return K


class Geometry(NamedTuple):
    """Configuration-dependent terms shared by the force and mass kernels."""

    ux: object
    uy: object
    uz: object
    iz: object  #: 1 / u_z
    c: object  #: c(s) = 1/(1 + u_z)
    c1: object  #: c'(s)
    c2: object  #: c''(s)
    R: tuple  #: rotation B_R_M (Eq. 6), row-major, columns r1, r2, z
    rho: tuple  #: R c_7, the platform COM offset in frame B, m
    ox: tuple  #: Omega_x = d omega / d ux'
    oy: tuple  #: Omega_y = d omega / d uy'
    pxy: object  #: Px / (r c)
    pyy: object  #: Py / (r c)
    dP: tuple  #: (dPx/dux', dPy/dux', dPx/duy', dPy/duy'), m
    legs: list  #: per leg (P_i u (2 components), g_i = u^T P_i u, d q_pi/d u_x, d q_pi/d u_y), q_pi = r c g_i


def _geometry(K: KernelConstants, q1, q2, q3, sqrt) -> Geometry:
    """The :class:`Geometry` of a configuration (components)."""
    r, c7 = K.r, K.com
    ux, uy = tilt(q1, q2, q3, K.ka, K.kb)
    _, uz, iz, c, c1, c2 = tilt_terms(ux, uy, sqrt)
    R = rotation_entries(ux, uy, uz, c)
    rho = (
        R[0] * c7[0] + R[1] * c7[1] + R[2] * c7[2],
        R[3] * c7[0] + R[4] * c7[1] + R[5] * c7[2],
        R[6] * c7[0] + R[7] * c7[1] + R[8] * c7[2],
    )
    # Omega_x = z x (1, 0, -ux/uz) + c uy z ; Omega_y = z x (0, 1, -uy/uz) - c ux z
    ox = (-uy * ux * iz + c * uy * ux, uz + ux * ux * iz + c * uy * uy, -uy + c * uy * uz)
    oy = (-uz - uy * uy * iz - c * ux * ux, ux * uy * iz - c * ux * uy, ux - c * ux * uz)
    # parasitic translation (Eq. 5): Px = r c pxy, Py = r c pyy, and dP/du'
    pxy, pyy = ux * uy, 0.5 * (ux * ux - uy * uy)
    dP = (
        r * (2.0 * c1 * ux * pxy + c * uy), r * (2.0 * c1 * ux * pyy + c * ux),
        r * (2.0 * c1 * uy * pxy + c * ux), r * (2.0 * c1 * uy * pyy - c * uy),
    )
    # passive joints q_pi = r c g_i and their gradients in u
    legs = [
        (px, py, g, r * (2.0 * c1 * g * ux + 2.0 * c * px), r * (2.0 * c1 * g * uy + 2.0 * c * py))
        for px, py, g in passive_forms(ux, uy)
    ]
    return Geometry(ux, uy, uz, iz, c, c1, c2, R, rho, ox, oy, pxy, pyy, dP, legs)


def _forces(K: KernelConstants, G: Geometry, v1, v2, v3, a1, a2, a3):
    """Forces (t1, t2, t3) for the geometry G and rates; components are floats or arrays."""
    r, ka, kb, mas, mps, m7, I = K.r, K.ka, K.kb, K.m_slider, K.m_passive, K.m_platform, K.inertia
    ks, g, ge = K.stiffness, K.gravity, K.gravity_legs
    ux, uy, uz, iz, c, c1, c2, pxy, pyy = G.ux, G.uy, G.uz, G.iz, G.c, G.c1, G.c2, G.pxy, G.pyy
    R, rho, ox, oy, dP, legs = G.R, G.rho, G.ox, G.oy, G.dP, G.legs
    R11, R12, R13, R21, R22, R23, R31, R32, R33 = R
    rx, ry, rz = rho
    dux, duy = tilt(v1, v2, v3, ka, kb)
    ddux, dduy = tilt(a1, a2, a3, ka, kb)
    ddmz = (a1 + a2 + a3) * (1.0 / 3.0)
    ud = ux * dux + uy * duy  # u . u'
    dd = dux * dux + duy * duy  # u' . u'
    ua = ux * ddux + uy * dduy  # u . u''
    duz = -ud * iz
    dduz = -(dd + duz * duz + ua) * iz
    # angular velocity and acceleration: omega = z x z' + kappa z, alpha = z x z'' + kappa' z + kappa z'
    cr = ux * duy - uy * dux
    kap = -c * cr
    dkap = -2.0 * c1 * ud * cr - c * (ux * dduy - uy * ddux)
    wx = uy * duz - uz * duy + kap * ux
    wy = uz * dux - ux * duz + kap * uy
    wz = ux * duy - uy * dux + kap * uz
    alx = uy * dduz - uz * dduy + dkap * ux + kap * dux
    aly = uz * ddux - ux * dduz + dkap * uy + kap * duy
    alz = ux * dduy - uy * ddux + dkap * uz + kap * duz
    # second derivative of the parasitic translation
    dc = 2.0 * c1 * ud
    ddc = 4.0 * c2 * ud * ud + 2.0 * c1 * (dd + ua)
    dpxy, ddpxy = dux * uy + ux * duy, ddux * uy + 2.0 * dux * duy + ux * dduy
    dpyy, ddpyy = ux * dux - uy * duy, dux * dux + ux * ddux - duy * duy - uy * dduy
    ax = r * (ddc * pxy + 2.0 * dc * dpxy + c * ddpxy)
    ay = r * (ddc * pyy + 2.0 * dc * dpyy + c * ddpyy)
    # COM acceleration a_P + alpha x rho + omega x (omega x rho), less gravity
    wr = wx * rx + wy * ry + wz * rz
    ww = wx * wx + wy * wy + wz * wz
    acx = ax + aly * rz - alz * ry + wx * wr - rx * ww
    acy = ay + alz * rx - alx * rz + wy * wr - ry * ww
    acz = ddmz + alx * ry - aly * rx + wz * wr - rz * ww
    acx, acy, acz = acx - g[0], acy - g[1], acz - g[2]
    Fx, Fy, Fz = m7 * acx, m7 * acy, m7 * acz
    # Euler torque in frame M: T_b = I alpha_b + omega_b x I omega_b, then T = R T_b
    wbx, wby, wbz = R11 * wx + R21 * wy + R31 * wz, R12 * wx + R22 * wy + R32 * wz, R13 * wx + R23 * wy + R33 * wz
    abx, aby, abz = R11 * alx + R21 * aly + R31 * alz, R12 * alx + R22 * aly + R32 * alz, R13 * alx + R23 * aly + R33 * alz
    (I00, I01, I02), (I10, I11, I12), (I20, I21, I22) = I
    hx = I00 * wbx + I01 * wby + I02 * wbz
    hy = I10 * wbx + I11 * wby + I12 * wbz
    hz = I20 * wbx + I21 * wby + I22 * wbz
    tbx = I00 * abx + I01 * aby + I02 * abz + wby * hz - wbz * hy
    tby = I10 * abx + I11 * aby + I12 * abz + wbz * hx - wbx * hz
    tbz = I20 * abx + I21 * aby + I22 * abz + wbx * hy - wby * hx
    # T + rho x F (world), projected on Omega_x, Omega_y; F projected on dP/du'
    Tx = R11 * tbx + R12 * tby + R13 * tbz + ry * Fz - rz * Fy
    Ty = R21 * tbx + R22 * tby + R23 * tbz + rz * Fx - rx * Fz
    Tz = R31 * tbx + R32 * tby + R33 * tbz + rx * Fy - ry * Fx
    fx = Fx * dP[0] + Fy * dP[1] + ox[0] * Tx + ox[1] * Ty + ox[2] * Tz
    fy = Fx * dP[2] + Fy * dP[3] + oy[0] * Tx + oy[1] * Ty + oy[2] * Tz
    # passive sliders and flexures (Eqs. 15-17, 37-43)
    for i, ((pux, puy, gi, gx, gy), dPd) in enumerate(zip(legs, quadratic_forms(dux, duy))):  # dPd = u'^T P_i u'
        ddqp = gx * ddux + gy * dduy + r * (
            4.0 * c2 * gi * ud * ud + 8.0 * c1 * ud * (pux * dux + puy * duy) + 2.0 * c1 * gi * dd + 2.0 * c * dPd
        )
        force = mps[i] * ddqp - mps[i] * ge[i] + ks[i] * r * c * gi
        fx = fx + force * gx
        fy = fy + force * gy
    # tau = A^T f plus the sliders' vertical inertia and weight
    third = Fz * (1.0 / 3.0)
    gz = g[2]
    t1 = -2.0 * kb * fy + third + mas[0] * (a1 - gz)
    t2 = ka * fx + kb * fy + third + mas[1] * (a2 - gz)
    t3 = -ka * fx + kb * fy + third + mas[2] * (a3 - gz)
    return t1, t2, t3


def _mass(K: KernelConstants, G: Geometry):
    r"""Upper triangle (m11, m12, m13, m22, m23, m33) of :math:`\tilde M` (Eq. 48).

    :math:`\tilde M = \mathrm{diag}(m_a+m_p) + A^\top M_\nu A` with
    :math:`M_\nu = m_7 J_c^\top J_c + J_\Omega^\top\mathcal I_7 J_\Omega + \sum_i m_{p,i}\nabla q_{pi}\nabla q_{pi}^\top`
    in :math:`\nu = (\dot u_x, \dot u_y, \dot M_z)`; COM Jacobian columns
    :math:`\partial_{\nu_m}\dot P + \Omega_m\times\rho` (m = x, y) and :math:`e_z`.
    """
    ka, kb, mas, mps, m7, I = K.ka, K.kb, K.m_slider, K.m_passive, K.m_platform, K.inertia
    R11, R12, R13, R21, R22, R23, R31, R32, R33 = G.R
    rx, ry, rz = G.rho
    ox0, ox1, ox2 = G.ox
    oy0, oy1, oy2 = G.oy
    dP0, dP1, dP2, dP3 = G.dP
    # COM Jacobian columns for ux', uy' (the Mz' column is e_z)
    jx0, jx1, jx2 = dP0 + ox1 * rz - ox2 * ry, dP1 + ox2 * rx - ox0 * rz, ox0 * ry - ox1 * rx
    jy0, jy1, jy2 = dP2 + oy1 * rz - oy2 * ry, dP3 + oy2 * rx - oy0 * rz, oy0 * ry - oy1 * rx
    # Omega_m in frame M (R^T Omega_m), then the rotational inertia terms
    bx0, bx1, bx2 = R11 * ox0 + R21 * ox1 + R31 * ox2, R12 * ox0 + R22 * ox1 + R32 * ox2, R13 * ox0 + R23 * ox1 + R33 * ox2
    by0, by1, by2 = R11 * oy0 + R21 * oy1 + R31 * oy2, R12 * oy0 + R22 * oy1 + R32 * oy2, R13 * oy0 + R23 * oy1 + R33 * oy2
    (I00, I01, I02), (_, I11, I12), (_, _, I22) = I
    ix0, ix1, ix2 = I00 * bx0 + I01 * bx1 + I02 * bx2, I01 * bx0 + I11 * bx1 + I12 * bx2, I02 * bx0 + I12 * bx1 + I22 * bx2
    mxx = m7 * (jx0 * jx0 + jx1 * jx1 + jx2 * jx2) + bx0 * ix0 + bx1 * ix1 + bx2 * ix2
    mxy = m7 * (jx0 * jy0 + jx1 * jy1 + jx2 * jy2) + by0 * ix0 + by1 * ix1 + by2 * ix2
    myy = m7 * (jy0 * jy0 + jy1 * jy1 + jy2 * jy2) + (
        by0 * (I00 * by0 + I01 * by1 + I02 * by2) + by1 * (I01 * by0 + I11 * by1 + I12 * by2)
        + by2 * (I02 * by0 + I12 * by1 + I22 * by2)
    )
    for mp, (_, _, _, gx, gy) in zip(mps, G.legs):
        mxx, mxy, myy = mxx + mp * gx * gx, mxy + mp * gx * gy, myy + mp * gy * gy
    mxz, myz, mzz = m7 * jx2, m7 * jy2, m7
    # A^T M_nu A, A = [[0, ka, -ka], [-2kb, kb, kb], [1/3, 1/3, 1/3]]; first M_nu A, column by column
    t = 1.0 / 3.0
    ay1, az1 = -2.0 * kb * myy + t * myz, -2.0 * kb * myz + t * mzz
    ax2, ay2, az2 = ka * mxx + kb * mxy + t * mxz, ka * mxy + kb * myy + t * myz, ka * mxz + kb * myz + t * mzz
    ax3, ay3, az3 = -ka * mxx + kb * mxy + t * mxz, -ka * mxy + kb * myy + t * myz, -ka * mxz + kb * myz + t * mzz
    return (
        -2.0 * kb * ay1 + t * az1 + mas[0],
        -2.0 * kb * ay2 + t * az2,
        -2.0 * kb * ay3 + t * az3,
        ka * ax2 + kb * ay2 + t * az2 + mas[1],
        ka * ax3 + kb * ay3 + t * az3,
        -ka * ax3 + kb * ay3 + t * az3 + mas[2],
    )


def _solve_spd3(m, b):
    """x with M x = b for a symmetric 3x3 M given by its upper triangle (Cramer's rule, componentwise)."""
    m11, m12, m13, m22, m23, m33 = m
    c11, c12, c13 = m22 * m33 - m23 * m23, m13 * m23 - m12 * m33, m12 * m23 - m13 * m22
    c22, c23, c33 = m11 * m33 - m13 * m13, m12 * m13 - m11 * m23, m11 * m22 - m12 * m12
    inv = 1.0 / (m11 * c11 + m12 * c12 + m13 * c13)
    b1, b2, b3 = b
    return (
        (c11 * b1 + c12 * b2 + c13 * b3) * inv,
        (c12 * b1 + c22 * b2 + c23 * b3) * inv,
        (c13 * b1 + c23 * b2 + c33 * b3) * inv,
    )


def inverse_dynamics_scalar(K: KernelConstants, q1, q2, q3, v1, v2, v3, a1, a2, a3, sqrt):
    r"""Active forces :math:`(\tau_1,\tau_2,\tau_3)` (N) of Eq. (47) for one sample or equally shaped arrays
    of positions (m), velocities (m/s) and accelerations (m/s^2); ``sqrt`` is ``math.sqrt``, ``np.sqrt`` or symbolic."""
    return _forces(K, _geometry(K, q1, q2, q3, sqrt), v1, v2, v3, a1, a2, a3)


def mass_matrix_scalar(K: KernelConstants, q1, q2, q3, sqrt):
    r""":math:`\tilde M(q_a)` (Eq. 48, kg) as a row-major 9-tuple."""
    m11, m12, m13, m22, m23, m33 = _mass(K, _geometry(K, q1, q2, q3, sqrt))
    return m11, m12, m13, m12, m22, m23, m13, m23, m33


def forward_dynamics_scalar(K: KernelConstants, q1, q2, q3, v1, v2, v3, t1, t2, t3, sqrt):
    r""":math:`\ddot q_a = \tilde M^{-1}(\tau_a - \tilde C\dot q_a - \tilde N)` (m/s^2) under forces ``t`` (N)."""
    G = _geometry(K, q1, q2, q3, sqrt)
    b1, b2, b3 = _forces(K, G, v1, v2, v3, 0.0, 0.0, 0.0)
    return _solve_spd3(_mass(K, G), (t1 - b1, t2 - b2, t3 - b3))


def flat_constants(K: KernelConstants) -> np.ndarray:
    """The numbers of K depth first, as the read-only float64 array ``k`` of the compiled kernel."""

    def walk(x):
        return [y for item in x for y in walk(item)] if isinstance(x, tuple) else [float(x)]

    k = np.array(walk(K), dtype=float)
    k.flags.writeable = False
    return k


class ForceTerms(NamedTuple):
    """The parts of :math:`\tau_a` (Eq. 47), each (..., 3) in N."""

    inertial: np.ndarray  #: :math:`\tilde M\ddot q_a`
    coriolis: np.ndarray  #: :math:`\tilde C\dot q_a`
    gravity: np.ndarray  #: :math:`\tilde N_G`
    stiffness: np.ndarray  #: :math:`\tilde N_K`

    @property
    def total(self) -> np.ndarray:
        r""":math:`\tau_a = \tilde M\ddot q_a + \tilde C\dot q_a + \tilde N_G + \tilde N_K`."""
        return self.inertial + self.coriolis + self.gravity + self.stiffness


def scalar_forward_dynamics(params: Params):
    r"""A plain-float function ``f(q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (a1, a2, a3)`` (SI units).

    :func:`forward_dynamics_scalar` bound to the parameters, without any numpy call, for
    integrators stepping one state at a time (a few tens of microseconds per call).
    """
    K = constants(params)
    sqrt = math.sqrt

    def f(q1, q2, q3, v1, v2, v3, t1, t2, t3):
        return forward_dynamics_scalar(K, q1, q2, q3, v1, v2, v3, t1, t2, t3, sqrt)

    return f


def broadcast_rows(arrays: list) -> tuple[tuple, list[np.ndarray]]:
    """The broadcast shape ``(..., 3)`` of ``arrays`` and each array as float64 C-contiguous rows ``(n, 3)``
    (a :class:`ValueError` naming the shape when the last axis is not 3)."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    if shape[-1:] != (3,):
        raise ValueError(f"inputs must be shaped (..., 3), got {shape}")
    return shape, [np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, 3)) for a in arrays]


def evaluate(func, K: KernelConstants, arrays: list, n_out: int) -> np.ndarray:
    r"""``func(K, *components, sqrt)`` (one of the ``*_scalar`` functions above) on (..., 3) arrays, broadcast,
    in numpy: a single sample in Python floats (``math.sqrt``), a batch in chunks of :data:`CHUNK` samples
    (``np.sqrt``); the ``n_out`` results on the last axis. Out of reach (:math:`|u| \ge 1`) gives NaN on both
    paths, without a warning."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    if all(a.shape == (3,) for a in arrays):
        comps = [x for a in arrays for x in a.tolist()]
        try:
            return np.array(func(K, *comps, math.sqrt))
        except (ValueError, ZeroDivisionError, OverflowError):  # out of reach (|u| >= 1): NaN, as for arrays
            return np.full(n_out, np.nan)
    shape, flat = broadcast_rows(arrays)
    n = flat[0].shape[0]
    if n == 1:  # a batch of one: the float path
        return evaluate(func, K, [f[0] for f in flat], n_out).reshape(shape[:-1] + (n_out,))
    out = np.empty((n, n_out))
    for lo in range(0, n, CHUNK):
        comps = [f[lo : lo + CHUNK, j] for f in flat for j in range(3)]
        with np.errstate(all="ignore"):  # out of reach gives NaN without a warning, as documented
            res = func(K, *comps, np.sqrt)
        for j in range(n_out):
            out[lo : lo + CHUNK, j] = res[j]
    return out.reshape(shape[:-1] + (n_out,))

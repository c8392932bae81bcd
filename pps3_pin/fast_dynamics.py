r"""Fused, component-wise evaluation of the closed-form dynamics (Eq. 47) for speed.

:mod:`pps3_pin.dynamics` follows the paper's route term by term (6x6 quasi-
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
:math:`q_{pi} = r\,c\,u^\top P_iu` (:mod:`pps3_pin.passive`).

Every function here takes components (floats or equally shaped arrays) and
uses only arithmetic and a square root, so one code path serves a single
sample (Python floats, microseconds) and a batch (numpy arrays, a fraction of
a microsecond per sample). Tests check equality with the paper's route.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .params import Params, leg_directions

S3 = math.sqrt(3.0)
CHUNK = 32768  #: samples per chunk in batch calls (bounded memory, cache-friendly)


@lru_cache(maxsize=32)
def _constants(params: Params) -> tuple:
    p = params
    e = leg_directions()
    return (
        p.r,
        p.H,
        1.0 / (S3 * p.r),
        1.0 / (3.0 * p.r),
        tuple(p.m_active + p.m_passive),
        tuple(p.m_passive),
        float(p.m_platform),
        tuple(map(tuple, p.inertia_platform)),
        tuple(p.com_platform),
        tuple(p.stiffness),
        tuple(p.gravity),
        tuple(e @ p.gravity),
    )


def _kernel(K, q1, q2, q3, v1, v2, v3, a1, a2, a3, sqrt, gravity=True, springs=True):
    """Forces (t1, t2, t3) for one state; components are floats or arrays."""
    r, _, ka, kb, mas, mps, m7, I, c7, ks, g, ge = K
    # tilt and its rates (Eqs. 7-8)
    ux, uy = (q2 - q3) * ka, (q2 + q3 - 2.0 * q1) * kb
    dux, duy = (v2 - v3) * ka, (v2 + v3 - 2.0 * v1) * kb
    ddux, dduy = (a2 - a3) * ka, (a2 + a3 - 2.0 * a1) * kb
    ddmz = (a1 + a2 + a3) * (1.0 / 3.0)
    s = ux * ux + uy * uy
    uz = sqrt(1.0 - s)
    iz = 1.0 / uz
    c = 1.0 / (1.0 + uz)
    c1 = 0.5 * c * c * iz
    c2 = c * c1 * iz + 0.25 * c * c * iz * iz * iz
    ud = ux * dux + uy * duy  # u . u'
    dd = dux * dux + duy * duy  # u' . u'
    ua = ux * ddux + uy * dduy  # u . u''
    duz = -ud * iz
    dduz = -(dd + duz * duz + ua) * iz
    # angular velocity and acceleration, omega = z x z' + kappa z
    cr = ux * duy - uy * dux
    kap = -c * cr
    dkap = -2.0 * c1 * ud * cr - c * (ux * dduy - uy * ddux)
    wx = uy * duz - uz * duy + kap * ux
    wy = uz * dux - ux * duz + kap * uy
    wz = ux * duy - uy * dux + kap * uz
    alx = uy * dduz - uz * dduy + dkap * ux + kap * dux
    aly = uz * ddux - ux * dduz + dkap * uy + kap * duy
    alz = ux * dduy - uy * ddux + dkap * uz + kap * duz
    # rotation columns r1, r2, r3 = z (Eq. 6, exact form)
    cxy = c * ux * uy
    R11, R21, R31 = 1.0 - c * ux * ux, -cxy, -ux
    R12, R22, R32 = -cxy, 1.0 - c * uy * uy, -uy
    R13, R23, R33 = ux, uy, uz
    # COM offset rho = R c7 (world)
    rx = R11 * c7[0] + R12 * c7[1] + R13 * c7[2]
    ry = R21 * c7[0] + R22 * c7[1] + R23 * c7[2]
    rz = R31 * c7[0] + R32 * c7[1] + R33 * c7[2]
    # parasitic translation (Eq. 5): Px = r c ux uy, Py = r c (ux^2 - uy^2)/2 and its second derivative
    dc = 2.0 * c1 * ud
    ddc = 4.0 * c2 * ud * ud + 2.0 * c1 * (dd + ua)
    pxy, dpxy, ddpxy = ux * uy, dux * uy + ux * duy, ddux * uy + 2.0 * dux * duy + ux * dduy
    pyy = 0.5 * (ux * ux - uy * uy)
    dpyy = ux * dux - uy * duy
    ddpyy = dux * dux + ux * ddux - duy * duy - uy * dduy
    ax = r * (ddc * pxy + 2.0 * dc * dpxy + c * ddpxy)
    ay = r * (ddc * pyy + 2.0 * dc * dpyy + c * ddpyy)
    # COM acceleration: a_P + alpha x rho + omega x (omega x rho)
    wr = wx * rx + wy * ry + wz * rz
    ww = wx * wx + wy * wy + wz * wz
    acx = ax + aly * rz - alz * ry + wx * wr - rx * ww
    acy = ay + alz * rx - alx * rz + wy * wr - ry * ww
    acz = ddmz + alx * ry - aly * rx + wz * wr - rz * ww
    if gravity:
        acx, acy, acz = acx - g[0], acy - g[1], acz - g[2]
    Fx, Fy, Fz = m7 * acx, m7 * acy, m7 * acz
    # Euler torque in frame M: T_b = I alpha_b + omega_b x I omega_b, then T = R T_b
    wbx = R11 * wx + R21 * wy + R31 * wz
    wby = R12 * wx + R22 * wy + R32 * wz
    wbz = R13 * wx + R23 * wy + R33 * wz
    abx = R11 * alx + R21 * aly + R31 * alz
    aby = R12 * alx + R22 * aly + R32 * alz
    abz = R13 * alx + R23 * aly + R33 * alz
    (I00, I01, I02), (I10, I11, I12), (I20, I21, I22) = I
    hx = I00 * wbx + I01 * wby + I02 * wbz
    hy = I10 * wbx + I11 * wby + I12 * wbz
    hz = I20 * wbx + I21 * wby + I22 * wbz
    tbx = I00 * abx + I01 * aby + I02 * abz + wby * hz - wbz * hy
    tby = I10 * abx + I11 * aby + I12 * abz + wbz * hx - wbx * hz
    tbz = I20 * abx + I21 * aby + I22 * abz + wbx * hy - wby * hx
    # T + rho x F (world)
    Tx = R11 * tbx + R12 * tby + R13 * tbz + ry * Fz - rz * Fy
    Ty = R21 * tbx + R22 * tby + R23 * tbz + rz * Fx - rx * Fz
    Tz = R31 * tbx + R32 * tby + R33 * tbz + rx * Fy - ry * Fx
    # Omega_x = z x (1, 0, -ux/uz) + c uy z ; Omega_y = z x (0, 1, -uy/uz) - c ux z
    ox = -uy * ux * iz + c * uy * ux, uz + ux * ux * iz + c * uy * uy, -uy + c * uy * uz
    oy = -uz - uy * uy * iz - c * ux * ux, ux * uy * iz - c * ux * uy, ux - c * ux * uz
    # dP/du' (Eq. 5 differentiated)
    fx = Fx * r * (2.0 * c1 * ux * pxy + c * uy) + Fy * r * (2.0 * c1 * ux * pyy + c * ux)
    fy = Fx * r * (2.0 * c1 * uy * pxy + c * ux) + Fy * r * (2.0 * c1 * uy * pyy - c * uy)
    fx = fx + ox[0] * Tx + ox[1] * Ty + ox[2] * Tz
    fy = fy + oy[0] * Tx + oy[1] * Ty + oy[2] * Tz
    # passive sliders and flexures (Eqs. 15-17, 37-43): q_pi = r c g_i(u), g_i = u^T P_i u
    h = 0.5 * S3
    Pu = ((0.5 * ux, -1.5 * uy), (-ux - h * uy, -h * ux), (-ux + h * uy, h * ux))
    for i in range(3):
        pux, puy = Pu[i]
        gi = ux * pux + uy * puy
        gx = r * (2.0 * c1 * gi * ux + 2.0 * c * pux)  # d q_pi / d u_x
        gy = r * (2.0 * c1 * gi * uy + 2.0 * c * puy)
        # u'^T P_i u'  with P_i symmetric
        if i == 0:
            dPd = 0.5 * dux * dux - 1.5 * duy * duy
        else:
            sgn = -h if i == 1 else h
            dPd = -dux * dux + 2.0 * sgn * dux * duy
        ddqp = gx * ddux + gy * dduy + r * (
            4.0 * c2 * gi * ud * ud + 8.0 * c1 * ud * (pux * dux + puy * duy) + 2.0 * c1 * gi * dd + 2.0 * c * dPd
        )
        force = mps[i] * ddqp
        if gravity:
            force = force - mps[i] * ge[i]
        if springs:
            force = force + ks[i] * r * c * gi
        fx = fx + force * gx
        fy = fy + force * gy
    third = Fz * (1.0 / 3.0)
    t1 = -2.0 * kb * fy + third + mas[0] * (a1 - g[2] if gravity else a1)
    t2 = ka * fx + kb * fy + third + mas[1] * (a2 - g[2] if gravity else a2)
    t3 = -ka * fx + kb * fy + third + mas[2] * (a3 - g[2] if gravity else a3)
    return t1, t2, t3


def _batched(func, params: Params, arrays: list[np.ndarray], n_out: int) -> np.ndarray:
    """Run ``func(K, *components)`` on (..., 3) arrays, chunked; a single sample uses floats."""
    K = _constants(params)
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    if all(a.shape == (3,) for a in arrays):
        comps = [x for a in arrays for x in a.tolist()]
        return np.array(func(K, *comps, math.sqrt))
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    flat = [np.broadcast_to(a, shape).reshape(-1, 3) for a in arrays]
    n = flat[0].shape[0]
    out = np.empty((n, n_out))
    for lo in range(0, n, CHUNK):
        comps = [np.ascontiguousarray(f[lo : lo + CHUNK, j]) for f in flat for j in range(3)]
        res = func(K, *comps, np.sqrt)
        for j in range(n_out):
            out[lo : lo + CHUNK, j] = res[j]
    return out.reshape(shape[:-1] + (n_out,))


def inverse_dynamics(qa, dqa, ddqa, params: Params) -> np.ndarray:
    r"""Active forces :math:`\tau_a` (N) of Eq. (47), (..., 3); same values as
    :func:`pps3_pin.dynamics.force_terms` ``.total``."""
    return _batched(_kernel, params, [qa, dqa, ddqa], 3)


def _mass_kernel(K, q1, q2, q3, sqrt):
    r"""Row-major entries of :math:`\tilde M` (Eq. 48) as :math:`\mathrm{diag}(m_a+m_p) + A^\top M_\nu A`.

    :math:`M_\nu = m_7 J_c^\top J_c + J_\Omega^\top\mathcal I_7 J_\Omega + \sum_i m_{p,i}\nabla q_{pi}\nabla q_{pi}^\top`
    in :math:`\nu = (\dot u_x, \dot u_y, \dot M_z)`, with the COM Jacobian columns
    :math:`\partial_{\nu_m}\dot P + \Omega_m\times\rho` (m = x, y) and :math:`e_z`.
    """
    r, _, ka, kb, mas, mps, m7, I, c7, _, _, _ = K
    ux, uy = (q2 - q3) * ka, (q2 + q3 - 2.0 * q1) * kb
    s = ux * ux + uy * uy
    uz = sqrt(1.0 - s)
    iz = 1.0 / uz
    c = 1.0 / (1.0 + uz)
    c1 = 0.5 * c * c * iz
    cxy = c * ux * uy
    R = ((1.0 - c * ux * ux, -cxy, ux), (-cxy, 1.0 - c * uy * uy, uy), (-ux, -uy, uz))
    rho = [R[k][0] * c7[0] + R[k][1] * c7[1] + R[k][2] * c7[2] for k in range(3)]
    pxy, pyy = ux * uy, 0.5 * (ux * ux - uy * uy)
    om = (
        (-uy * ux * iz + c * uy * ux, uz + ux * ux * iz + c * uy * uy, -uy + c * uy * uz),
        (-uz - uy * uy * iz - c * ux * ux, ux * uy * iz - c * ux * uy, ux - c * ux * uz),
    )
    dP = (
        (r * (2.0 * c1 * ux * pxy + c * uy), r * (2.0 * c1 * ux * pyy + c * ux)),
        (r * (2.0 * c1 * uy * pxy + c * ux), r * (2.0 * c1 * uy * pyy - c * uy)),
    )
    jc = []
    io = []
    for m in range(2):
        o = om[m]
        jc.append((dP[m][0] + o[1] * rho[2] - o[2] * rho[1], dP[m][1] + o[2] * rho[0] - o[0] * rho[2],
                   o[0] * rho[1] - o[1] * rho[0]))
        ob = [R[0][k] * o[0] + R[1][k] * o[1] + R[2][k] * o[2] for k in range(3)]  # R^T o
        io.append([I[k][0] * ob[0] + I[k][1] * ob[1] + I[k][2] * ob[2] for k in range(3)])  # I R^T o
        io[m] = ob, io[m]
    h = 0.5 * S3
    Pu = ((0.5 * ux, -1.5 * uy), (-ux - h * uy, -h * ux), (-ux + h * uy, h * ux))
    mxx = mxy = myy = 0.0
    for i in range(3):
        gi = ux * Pu[i][0] + uy * Pu[i][1]
        gx = r * (2.0 * c1 * gi * ux + 2.0 * c * Pu[i][0])
        gy = r * (2.0 * c1 * gi * uy + 2.0 * c * Pu[i][1])
        mxx, mxy, myy = mxx + mps[i] * gx * gx, mxy + mps[i] * gx * gy, myy + mps[i] * gy * gy
    (bx, ix), (by, iy) = io
    mxx = mxx + m7 * (jc[0][0] ** 2 + jc[0][1] ** 2 + jc[0][2] ** 2) + bx[0] * ix[0] + bx[1] * ix[1] + bx[2] * ix[2]
    myy = myy + m7 * (jc[1][0] ** 2 + jc[1][1] ** 2 + jc[1][2] ** 2) + by[0] * iy[0] + by[1] * iy[1] + by[2] * iy[2]
    mxy = mxy + m7 * (jc[0][0] * jc[1][0] + jc[0][1] * jc[1][1] + jc[0][2] * jc[1][2]) + (
        bx[0] * iy[0] + bx[1] * iy[1] + bx[2] * iy[2]
    )
    mxz, myz, mzz = m7 * jc[0][2], m7 * jc[1][2], m7
    # A^T M_nu A with A rows (0, ka, -ka), (-2kb, kb, kb), (1/3, 1/3, 1/3)
    cols = ((0.0, -2.0 * kb, 1.0 / 3.0), (ka, kb, 1.0 / 3.0), (-ka, kb, 1.0 / 3.0))
    Mn = ((mxx, mxy, mxz), (mxy, myy, myz), (mxz, myz, mzz))
    MA = [[Mn[i][0] * cols[j][0] + Mn[i][1] * cols[j][1] + Mn[i][2] * cols[j][2] for j in range(3)] for i in range(3)]
    out = []
    for i in range(3):
        for j in range(3):
            v = cols[i][0] * MA[0][j] + cols[i][1] * MA[1][j] + cols[i][2] * MA[2][j]
            out.append(v + mas[i] if i == j else v)
    return tuple(out)


def _mass_and_bias(K, q1, q2, q3, v1, v2, v3, t1, t2, t3, sqrt):
    """Entries of M~ (row-major, 9), and tau - (C~ qdot + N~) (3)."""
    b = _kernel(K, q1, q2, q3, v1, v2, v3, 0.0, 0.0, 0.0, sqrt)
    return _mass_kernel(K, q1, q2, q3, sqrt) + (t1 - b[0], t2 - b[1], t3 - b[2])


def mass_matrix(qa, params: Params) -> np.ndarray:
    r""":math:`\tilde M(q_a)` (Eq. 48), (..., 3, 3), column k = inertial forces for :math:`\ddot q_{ak}=1`."""
    qa = np.asarray(qa, dtype=float)
    z = np.zeros_like(qa)
    out = _batched(_mass_and_bias, params, [qa, z, z], 12)
    return out[..., :9].reshape(out.shape[:-1] + (3, 3))


def forward_dynamics(qa, dqa, tau, params: Params) -> np.ndarray:
    r""":math:`\ddot q_a = \tilde M^{-1}(\tau_a - \tilde C\dot q_a - \tilde N)`, (..., 3)."""
    out = _batched(_mass_and_bias, params, [qa, dqa, tau], 12)
    if out.ndim == 1:
        return _solve3(out[:9], out[9:])
    M = out[..., :9].reshape(out.shape[:-1] + (3, 3))
    return np.linalg.solve(M, out[..., 9:, None])[..., 0]


def _solve3(m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a 3x3 system given row-major entries (Cramer's rule; M~ is SPD and well conditioned)."""
    a, b_, c, d, e, f, g, h, i = m
    A = e * i - f * h
    B = f * g - d * i
    C = d * h - e * g
    det = a * A + b_ * B + c * C
    x = (b[0] * A + b[1] * (c * h - b_ * i) + b[2] * (b_ * f - c * e)) / det
    y = (b[0] * B + b[1] * (a * i - c * g) + b[2] * (c * d - a * f)) / det
    zz = (b[0] * C + b[1] * (b_ * g - a * h) + b[2] * (a * e - b_ * d)) / det
    return np.array([x, y, zz])

r"""The linear systems of the closures at one configuration, solved through one inverse.

Stack the actuator selection :math:`S` (na x nv, one unit row per actuated
velocity) on the closure Jacobian :math:`J` (nc x nv) into the *closure system*

.. math::  K = \begin{bmatrix} S \\ -J \end{bmatrix} \in \mathbb{R}^{(n_a + n_c) \times n_v}.

Every per-sample operation of :mod:`closed_loop` is a solve with :math:`K` or
:math:`K^T` (:mod:`.tangent`, :mod:`.dynamics`):

* velocities :math:`v = G\dot q_a` with :math:`K v = [\dot q_a; 0]`, so the tangent
  basis is the first :math:`n_a` columns of :math:`K^{-1}`: :math:`G = K^{-1}[:, :n_a]`;
* consistent accelerations, :math:`J a + \dot J v = 0`: :math:`K a = [\ddot q_a; \dot J v]`;
* inverse dynamics, :math:`S^T \tau_a + J^T \lambda = \tau_{tree}`:
  :math:`K^T [\tau_a; -\lambda] = \tau_{tree}` (the KKT system, transposed).

With the velocities ordered (actuated, passive), :math:`K = [[I, 0], [-J_a, -J_f]]`,
so :math:`K` is regular exactly when the passive-joint block :math:`J_f` is, and

.. math::  K^{-1} = \begin{bmatrix} I & 0 \\ G_f & -J_f^{-1} \end{bmatrix},
           \qquad G_f = -J_f^{-1} J_a .

:class:`ClosureSystem` computes :math:`K^{-1}` once per configuration (LAPACK
``getrf`` + ``getri``; for redundant closure rows, ``na + nc > nv``, the
pseudo-inverse of a truncated SVD, exact for the consistent systems above and
least-norm for the multipliers) and sets its actuated rows to their exact value
:math:`[I\ 0]`, so that actuated components pass through unchanged. Every solve is
then one matrix-vector product: several solves per sample with a 12 x 12 system
cost less Python overhead this way than as triangular solves, and the rounding
is that of an LU solve for the well-conditioned systems accepted. The reciprocal
condition number is exact in the 1-norm, :math:`1/(\|K\|_1 \|K^{-1}\|_1)` (or
:math:`\sigma_{min}/\sigma_{max}`); below a threshold the system is *singular*
(the passive joints are not determined by the actuated ones).

LAPACK is called directly, and products use ``ndarray.dot``: numpy's ``linalg``
wrappers and the ``@`` operator cost several times more per call on arrays this small.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

_getrf, _getri, _lange, _gesv = lapack.dgetrf, lapack.dgetri, lapack.dlange, lapack.dgesv
_EPS = np.finfo(float).eps


class ClosureLayout:
    """The fixed part of :math:`K` for a mechanism: sizes, index sets and work buffers."""

    def __init__(self, nv: int, act_v: np.ndarray, nc: int):
        """``act_v``: the velocities imposed (the independent ones), ``nc`` closure rows (the kept ones)."""
        na = act_v.size
        self.nv, self.na, self.nc = nv, na, nc
        self.act_v = act_v
        self.free_v = np.setdiff1d(np.arange(nv), act_v)
        self._K = np.zeros((na + nc, nv))
        self._range = np.arange(na + nc, dtype=np.int32)  # LAPACK's pivots when no row is swapped
        self._K[np.arange(na), act_v] = 1.0
        self._closure_rows = self._K[na:]  # a view: -J is written here
        # the exact actuated rows of K^{-1}, [I 0], as flat (C-order) indices and values for ndarray.put
        self._unit_index = (act_v[:, None] * (na + nc) + np.arange(na + nc)).ravel()
        self._unit_values = np.eye(na, na + nc).ravel()

    def system(self, J: np.ndarray) -> ClosureSystem:
        """The closure system of Jacobian ``J`` (nc x nv)."""
        np.negative(J, out=self._closure_rows)
        return ClosureSystem(self._K, self)


class ClosureSystem:
    """Inverse (or pseudo-inverse) ``inverse`` (nv x (na + nc)) of :math:`K = [S; -J]`, tangent basis ``G``.

    ``G`` (nv x na) is (a copy of) the first na columns of ``inverse``; ``Gf`` its passive rows.
    """

    __slots__ = ("G", "_free_v", "inverse", "rcond", "sign")

    def __init__(self, K: np.ndarray, layout: ClosureLayout):
        m, n = K.shape
        self._free_v = layout.free_v
        if m == n:
            # factor K^T, the Fortran-ordered view of the C-ordered K (no copy): (K^T)^{-1} = (K^{-1})^T
            KT = K.T
            lu, piv, info = _getrf(KT)
            if info == 0:
                inv_t, info = _getri(lu, piv)
            if info != 0:  # exactly singular: a zero pivot
                self.rcond, self.sign = 0.0, 0
                inv_t = np.full((m, n), np.nan, order="F")
            else:
                self.rcond = 1.0 / (_lange("I", KT) * _lange("I", inv_t))
                # sign of det K (the assembly branch, see .assembly): product of the LU diagonal, row swaps
                odd = np.count_nonzero(piv != layout._range) % 2
                self.sign = -1 if (lu.diagonal().prod() < 0.0) != odd else 1
        else:
            U, s, Vt = np.linalg.svd(K, full_matrices=False)
            self.rcond = float(s[-1] / s[0]) if s[0] > 0.0 else 0.0
            keep = s > s[0] * max(m, n) * _EPS
            inv_t = (U[:, keep] / s[keep]).dot(Vt[keep])
            self.sign = 0
        inv = inv_t.T
        inv.put(layout._unit_index, layout._unit_values)
        self.inverse = inv
        self.G = inv_t[: layout.na].T.copy()

    @property
    def Gf(self) -> np.ndarray:
        r"""Passive rows of the tangent basis, :math:`G_f = -J_f^{-1} J_a` (nf x na)."""
        return self.G[self._free_v]

    def singular(self, rcond_min: float) -> bool:
        """True when the reciprocal condition number of :math:`K` is below ``rcond_min`` (or not finite)."""
        return not self.rcond >= rcond_min

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``x`` (nv,) with ``K x = rhs`` (na + nc,) (least squares if ``K`` is not square)."""
        return self.inverse.dot(rhs)

    def solve_transpose(self, rhs: np.ndarray) -> np.ndarray:
        """Least-norm ``y`` (na + nc,) with ``K^T y = rhs`` (nv,)."""
        return self.inverse.T.dot(rhs)


def newton_step(Jf: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``x`` with ``Jf x = e`` (``Jf`` nc x nf): LU when square and regular, least-norm least squares otherwise."""
    if Jf.shape[0] == Jf.shape[1]:
        _, _, x, info = _gesv(Jf, e)
        if info == 0:
            return x  # a non-finite x shows as a non-finite residual at the next iterate
    return np.linalg.lstsq(Jf, e, rcond=None)[0]


def least_squares(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solution of ``A x = b``: LU when ``A`` is square and regular, least-norm least squares otherwise."""
    if A.shape[0] == A.shape[1]:
        _, _, x, info = _gesv(A, b)
        if info == 0:
            return x
    return np.linalg.lstsq(A, b, rcond=None)[0]


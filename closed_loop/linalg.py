r"""Small dense solves of the closure equations, with a rank check.

The closure Jacobian :math:`J` (nc x nv) splits into the columns of the actuated
joints, :math:`J_a`, and those of the passive (free) joints, :math:`J_f`
(nc x nf). Every operation of :mod:`closed_loop` solves with :math:`J_f`:
Newton steps :math:`J_f\,\delta = -e`, the tangent basis
:math:`J_f G_f = -J_a`, and the multipliers :math:`J_f^T \lambda = \tau_f`.

:class:`FreeJacobian` factors :math:`J_f` once per configuration: LU (LAPACK
``getrf``) when it is square, with the reciprocal condition number from
``gecon``; otherwise (redundant closure rows, ``nc > nf``) a truncated SVD, whose
pseudo-inverse gives the exact solution of the consistent systems above and the
least-norm multipliers. :math:`J_f` is *singular* when its rank is below nf
(the passive joints are not determined by the actuated ones).

LAPACK is called directly: numpy's wrappers cost several microseconds per
call, which would dominate the per-sample time of a 9 x 9 system.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

_getrf, _getrs, _gecon, _lange, _gesv = lapack.dgetrf, lapack.dgetrs, lapack.dgecon, lapack.dlange, lapack.dgesv
_EPS = np.finfo(float).eps


class FreeJacobian:
    """Factorization of the passive-joint block ``Jf`` (nc x nf, nc >= nf) of a closure Jacobian."""

    __slots__ = ("rcond", "_lu", "_piv", "_pinv")

    def __init__(self, Jf: np.ndarray):
        nc, nf = Jf.shape
        self._lu = self._piv = self._pinv = None
        if nf == 0:  # every joint actuated: nothing to solve for
            self.rcond = float("inf")
            self._pinv = np.zeros((0, nc))
        elif nc == nf:
            lu, piv, info = _getrf(Jf)
            if info > 0:
                self.rcond = 0.0
            else:
                self.rcond = float(_gecon(lu, _lange("1", Jf), norm="1")[0])
            self._lu, self._piv = lu, piv
        else:
            U, s, Vt = np.linalg.svd(Jf, full_matrices=False)
            self.rcond = float(s[-1] / s[0]) if s[0] > 0.0 else 0.0
            keep = s > s[0] * max(nc, nf) * _EPS
            self._pinv = (Vt[keep].T / s[keep]) @ U[:, keep].T

    @staticmethod
    def newton_step(Jf: np.ndarray, e: np.ndarray) -> np.ndarray:
        """``x`` with ``Jf x = e``: LU when ``Jf`` is square and regular, least-norm least squares otherwise."""
        if Jf.shape[0] == Jf.shape[1]:
            lu, piv, info = _getrf(Jf)
            if info == 0:
                x = _getrs(lu, piv, e)[0]
                if math.isfinite(x @ x):
                    return x
        return np.linalg.lstsq(Jf, e, rcond=None)[0]

    def singular(self, rcond_min: float) -> bool:
        """True when the reciprocal condition number of ``Jf`` is below ``rcond_min`` (or not finite)."""
        return not self.rcond >= rcond_min

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``x`` with ``Jf x = rhs`` (least squares if ``Jf`` is not square); ``rhs`` (nc,) or (nc, k)."""
        if self._pinv is not None:
            return self._pinv @ rhs
        if rhs.ndim == 1:
            return _getrs(self._lu, self._piv, rhs)[0]
        # Column by column: OpenBLAS may thread the multi-right-hand-side getrs, which costs
        # ~100 us instead of ~1 us per call when its threads compete with other work.
        out = np.empty(rhs.shape)
        for j in range(rhs.shape[1]):
            out[:, j] = _getrs(self._lu, self._piv, rhs[:, j])[0]
        return out

    def solve_transpose(self, rhs: np.ndarray) -> np.ndarray:
        """Least-norm ``y`` with ``Jf^T y = rhs``; ``rhs`` (nf,)."""
        if self._pinv is not None:
            return self._pinv.T @ rhs
        return _getrs(self._lu, self._piv, rhs, trans=1)[0]


def least_squares(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solution of ``A x = b``: LU when ``A`` is square and regular, least-norm least squares otherwise."""
    if A.shape[0] == A.shape[1]:
        _, _, x, info = _gesv(A, b)
        if info == 0:
            return x
    return np.linalg.lstsq(A, b, rcond=None)[0]

r"""The workspace of the 3PPS: which joint vectors the mechanism can take.

A sample :math:`q_a` (m) is inside when it is finite, its tilt is below one
(:math:`|u| < 1`, Eqs. 7-8), every active joint is within the stroke and every
passive joint :math:`q_p(q_a)` (Eqs. 15-17) within the flexure range, all limits
being parameters (:class:`~pps3_pin.mechanism.params.Params`). :func:`check_workspace`
raises a :class:`~pps3_pin.errors.WorkspaceError` naming the first offending
sample, the limit and the excess; :func:`workspace_mask` is the same test as a
boolean mask. Both are re-exported by :mod:`pps3_pin.mechanism.kinematics`.
"""

from __future__ import annotations

import math

import numpy as np

from pps3_pin.errors import WorkspaceError
from pps3_pin.mechanism.geometry import pose_coefficients, quadratic_forms, tilt
from pps3_pin.mechanism.kinematics import forward
from pps3_pin.mechanism.params import Params, resolve
from pps3_pin.mechanism.passive import passive_joints


def check_workspace(qa: np.ndarray, params: Params | None = None, what: str = "joint vector") -> None:
    r"""Raise :class:`WorkspaceError` if any sample is outside the workspace.

    Checked, in this order: finite values; tilt :math:`|u| < 1`; active stroke;
    passive flexure range (Eqs. 15-17). The message names the first offending
    sample (flat index; ``WorkspaceError.index``), the limit and by how much its worst
    joint exceeds it. :func:`workspace_mask` is the same test as a boolean mask.
    """
    p = resolve(params)
    qa = np.asarray(qa, dtype=float)
    if qa.shape == (3,) and _inside_one(qa.tolist(), p):
        return  # the common single-sample case in plain floats; any doubt goes to the full check below
    if qa.shape[-1:] != (3,):
        problem = f"must have 3 components, got shape {qa.shape}"
        raise WorkspaceError(f"{what} {problem}", limit="shape", problem=problem)
    flat = qa.reshape(-1, 3)
    bad = ~np.isfinite(flat).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise _error(what, i, "is not finite", str(flat[i].tolist()), limit="finite")
    pose = forward(flat, p)
    tilt = np.hypot(pose[:, 0], pose[:, 1])
    if (tilt >= 1.0).any():
        i = int(np.argmax(tilt >= 1.0))
        raise _error(what, i, "is out of reach", f"tilt |u| = {tilt[i]:.6g} >= 1", limit="tilt |u| < 1",
                     coordinate="tilt", value=float(tilt[i]), bound=1.0, excess=float(tilt[i] - 1.0))
    _check_range(flat, p.active_stroke, "active stroke", "qa", what)
    _check_range(passive_joints(flat, p), p.passive_range, "passive range", "qp", what)


def workspace_mask(qa: np.ndarray, params: Params | None = None, margin: float = 0.0) -> np.ndarray:
    """Boolean mask (...,) of the samples :func:`check_workspace` accepts, each limit shrunk by
    ``margin`` (m) on both sides."""
    p = resolve(params)
    qa = np.asarray(qa, dtype=float)
    ok = np.isfinite(qa).all(axis=-1)
    qa = np.where(ok[..., None], qa, 0.0)
    u = forward(qa, p)[..., :2]
    ok &= np.hypot(u[..., 0], u[..., 1]) < 1.0
    lo, hi = p.active_stroke
    ok &= ((qa >= lo + margin) & (qa <= hi - margin)).all(axis=-1)
    qp = passive_joints(np.where(ok[..., None], qa, 0.0), p)
    plo, phi = p.passive_range
    ok &= ((qp >= plo + margin) & (qp <= phi - margin)).all(axis=-1)
    return ok


def _inside_one(q: list[float], p: Params) -> bool:
    """True if one sample is certainly inside every limit of :func:`check_workspace` (same formulas)."""
    lo, hi = float(p.active_stroke[0]), float(p.active_stroke[1])
    if not all(lo <= x <= hi for x in q):  # also False for NaN
        return False
    q1, q2, q3 = q
    ux, uy = tilt(q1, q2, q3, *pose_coefficients(p.r))
    s = ux * ux + uy * uy
    if not s < 1.0:
        return False
    c = 1.0 / (1.0 + math.sqrt(1.0 - s))
    plo, phi = float(p.passive_range[0]), float(p.passive_range[1])
    for g in quadratic_forms(ux, uy):
        qp = p.r * c * g
        if not plo <= qp <= phi:
            return False
    return True


def _check_range(values: np.ndarray, limits: np.ndarray, name: str, symbol: str, what: str) -> None:
    lo, hi = float(limits[0]), float(limits[1])
    excess = np.maximum(lo - values, values - hi)
    if (excess > 0.0).any():
        i = int(np.argmax((excess > 0.0).any(axis=1)))  # the first offending sample,
        j = int(np.argmax(excess[i]))  # and its worst joint
        below = values[i, j] < lo
        detail = (f"{symbol}{j + 1} = {values[i, j]:.9g} m is {excess[i, j]:.3g} m {'below' if below else 'above'} "
                  f"[{lo:g}, {hi:g}] m")
        raise _error(what, i, f"is outside the {name}", detail, limit=name, coordinate=f"{symbol}{j + 1}",
                     value=float(values[i, j]), bound=lo if below else hi, excess=float(excess[i, j]))


def _error(what: str, index: int, problem: str, detail: str, **fields) -> WorkspaceError:
    """The :class:`WorkspaceError` "<what> <index> <problem>: <detail>" with its fields."""
    return WorkspaceError(f"{what} {index} {problem}: {detail}", index=int(index), problem=problem, detail=detail,
                          **fields)

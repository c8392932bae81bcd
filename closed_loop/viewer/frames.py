r"""What each frame of ``closed-loop view`` shows: the assembly, the closure residuals, the values panel.

For samples of the independent coordinates :math:`q_i` the tree is assembled on the reference branch
(:meth:`~closed_loop.ClosedLoopMechanism.assemble_independent`, each sample warm-started from the last);
per frame the panel lists the time (s), every independent coordinate (m or rad; a floating base's position
in m and quaternion, unitless; beyond :data:`MAX_ROWS` of them only the actuated ones and a "+N more" line
naming the other joints), the forces ``tau_J`` when they are given (N or N m), the largest residual of
each closure (m or rad; the first :data:`MAX_ROWS`, then the largest of the others) and, with the MuJoCo
ghost, the largest distance between the two engines' joint origins (m). :func:`frame_indices` resamples a
trajectory to the animation's frame rate.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from closed_loop.errors import ClosedLoopError
from closed_loop.viewer.scene import Frames

_PRISMATIC = ("PX", "PY", "PZ", "PrismaticUnaligned")
MAX_ROWS = 12  #: the panel lists at most this many independent coordinates, and as many closures


def frame_indices(t: np.ndarray, rate_hz: float = 25.0) -> np.ndarray:
    """Indices of the samples nearest to times t[0] + k / rate_hz (all samples if sparser), increasing."""
    t = np.asarray(t, dtype=float)
    grid = np.arange(t[0], t[-1] + 0.5 / rate_hz, 1.0 / rate_hz)
    idx = np.clip(np.searchsorted(t, grid), 0, len(t) - 1)
    prev = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[prev] - grid) <= np.abs(t[idx] - grid), prev, idx)
    return np.unique(np.append(idx, len(t) - 1))


def _joint_of(model: pin.Model, iq: int) -> int:
    """The joint whose positions hold coordinate ``iq`` of ``model``."""
    return next(j for j in range(1, model.njoints) if 0 <= iq - model.joints[j].idx_q < model.joints[j].nq)


def position_units(mech) -> list[str]:
    """The unit of every independent position (``mech.independent_q_names`` order): m, rad or 1."""
    model, out = mech.physics.model, []
    for iq in mech.split.ind_q:
        joint = model.joints[_joint_of(model, iq)]
        short = joint.shortname()
        if "FreeFlyer" in short:
            out.append("m" if iq - joint.idx_q < 3 else "1")
        elif "Spherical" in short:
            out.append("1")
        else:
            out.append("m" if short.endswith(_PRISMATIC) else "rad")
    return out


def closure_label(c) -> str:
    """How the panel names a closure: its two frames, or a coupling's name."""
    return c.name if c.frame_a is None else f"{c.frame_a} - {c.frame_b}"


def closure_residuals(mech, q: np.ndarray) -> np.ndarray:
    """Largest residual (m or rad) of each closure (n_closures,) at one configuration ``q`` (nq,)."""
    e = np.abs(mech.closure_residual(q)[0])
    out, row = [], 0
    for c in mech.closures:
        n = len(c.angular_rows)
        out.append(float(e[row : row + n].max()) if n else 0.0)
        row += n
    return np.array(out)


def compute_frames(mech, t: np.ndarray, qi: np.ndarray, tau: np.ndarray | None = None, ghost: bool = False,
                   label: str = "") -> Frames:
    """The frames of samples ``qi`` (n, ni_q) at times ``t`` (n,) s, with forces ``tau`` (n, na) if given."""
    qi = np.atleast_2d(np.asarray(qi, dtype=float))
    q = mech.assemble_independent(qi)
    placements = None
    if ghost:
        from closed_loop.viewer.scene import mujoco_ghost

        try:
            placements = mujoco_ghost(mech, qi)
        except ClosedLoopError as exc:
            raise ClosedLoopError(f"the MuJoCo ghost: {exc}") from None
    residuals = np.array([closure_residuals(mech, x) for x in q])
    offsets = None
    if placements is not None:
        data = mech.physics.model.createData()
        offsets = []
        for x, P in zip(q, placements):
            pin.forwardKinematics(mech.physics.model, data, x)
            origins = np.array([data.oMi[j].translation for j in range(mech.physics.model.njoints)])
            offsets.append(float(np.linalg.norm(origins - P[:, :3, 3], axis=-1).max()))
    texts = panel_texts(mech, np.asarray(t, dtype=float), qi, tau, residuals, offsets, label)
    return Frames(np.asarray(t, dtype=float).reshape(-1), q, placements, texts)


def panel_texts(mech, t: np.ndarray, qi: np.ndarray, tau: np.ndarray | None, residuals: np.ndarray,
                offsets: Sequence[float] | None, label: str) -> list[str]:
    """The values panel of every frame (module docstring)."""
    units = position_units(mech)
    names = list(mech.independent_q_names)
    acts = list(mech.independent_coordinates[: mech.split.na])
    width = max(len(n) for n in names + acts + [closure_label(c) for c in mech.closures] + ["x"])
    shown, more = _shown_coordinates(mech, names, acts, width + 16)  # as wide as the value rows
    closures = mech.closures[:MAX_ROWS]
    texts = []
    n = len(t)
    for i in range(n):
        head = f"t = {t[i]:.4f} s, frame {i + 1}/{n}" if n > 1 else "one configuration"
        lines = [f"{label or 'mechanism'} as closed_loop assembles it; {head}", "independent coordinates:"]
        lines += [f"  {names[k]:<{width}}  {qi[i, k]:+.6f} {units[k]}" for k in shown] + more
        if tau is not None:
            lines.append("actuator forces (N or N m):")
            lines += [f"  {name:<{width}}  {tau[i, k]:+.4f}" for k, name in enumerate(acts)]
        lines.append("closure residual (m or rad; red rod when open):")
        lines += [f"  {closure_label(c):<{width}}  {residuals[i, k]:.1e}" for k, c in enumerate(closures)]
        if len(closures) < len(mech.closures):
            rest = residuals[i, len(closures) :]
            lines.append(f"  +{len(rest)} more, up to {rest.max():.1e}")
        if offsets is not None:
            lines.append(f"magenta: MuJoCo's assembly, joints off by up to {offsets[i]:.1e} m")
        texts.append("\n".join(lines))
    return texts


def _shown_coordinates(mech, names: list[str], acts: list[str], width: int) -> tuple[list[int], list[str]]:
    """(indices of the independent coordinates the panel lists, its "+N more" line or none): all of them up to
    :data:`MAX_ROWS`, else the actuated ones (the first :data:`MAX_ROWS` when none is), the others summed up by
    joint name (lines ``width`` wide) so that the panel of a large model (a floating base, ball joints) leaves
    the scene visible."""
    if len(names) <= MAX_ROWS:
        return list(range(len(names))), []
    shown = [k for k, name in enumerate(names) if name in set(acts)][:MAX_ROWS] or list(range(MAX_ROWS))
    model, rest = mech.physics.model, []
    for k in sorted(set(range(len(names))) - set(shown)):
        name = model.names[_joint_of(model, mech.split.ind_q[k])]
        if name not in rest:
            rest.append(name)
    text = f"+{len(names) - len(shown)} more, of {', '.join(rest[:6])}{', ...' if len(rest) > 6 else ''}"
    return shown, textwrap.wrap(text, width, initial_indent="  ", subsequent_indent="    ", break_on_hyphens=False)

r"""Names and position indices of a mechanism's independent coordinates.

The independent velocities ``ind_v`` (:mod:`.structure`) are components of joints. Their
positions: a joint with :math:`n_q = n_v` gives one position per velocity; an unbounded
revolute (:math:`n_q = 2`: cos, sin; :math:`n_v = 1`) one position, its angle (rad). A joint
with several velocities and :math:`n_q \ne n_v` is made of *blocks* (:func:`blocks`), each
dependent or independent as a whole: a ball is one block (its quaternion x y z w, its angular
velocity in the joint frame, rad/s); a free flyer two, its translation (positions x y z in the
parent frame, m; velocities, the linear velocity in the body frame, m/s) and its rotation (the
quaternion; the angular velocity in the body frame). A block the closures see but that has free
motion inside it (a ball-ended rod's spin, a body pinned at one point inside its free joint) is
independent (:func:`split_blocks`). Names: a 1-dof joint's own name, else ``joint_k`` (k the
velocity component, or for positions the slot in the joint's configuration: a free flyer's
quaternion is ``joint_3`` .. ``joint_6``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from closed_loop.errors import MechanismError, shown
from closed_loop.springs import joint_id


class Independent(NamedTuple):
    """``ind_q`` (positions in q), ``angles`` ((slot in qi, cos index in q) of unbounded revolutes), names."""

    ind_q: np.ndarray
    angles: tuple[tuple[int, int], ...]
    names_v: tuple[str, ...]
    names_q: tuple[str, ...]
    joints: tuple[str, ...]


def independent(model: pin.Model, ind_v: np.ndarray) -> Independent:
    """The positions and names of the independent velocities ``ind_v`` of ``model``."""
    owner = [jid for jid in range(1, model.njoints) for _ in range(model.joints[jid].nv)]
    q_idx, q_names, v_names, joints, angles = [], [], [], [], []
    for v in ind_v:
        jid = owner[v]
        j, name, k = model.joints[jid], model.names[jid], int(v) - model.joints[jid].idx_v
        v_names.append(name if j.nv == 1 else f"{name}_{k}")
        joints.append(name)
        if j.nq == j.nv or j.nv == 1:
            if j.nq == 2:  # an unbounded revolute
                angles.append((len(q_idx), j.idx_q))
            q_idx.append(j.idx_q + k)
            q_names.append(v_names[-1])
        else:  # a block independent as a whole: its positions once, at its first velocity
            slots = _block_positions(model, jid, k)
            if slots is not None:
                q_idx += [j.idx_q + i for i in slots]
                q_names += [f"{name}_{i}" for i in slots]
    return Independent(np.array(q_idx, dtype=int), tuple(angles), tuple(v_names), tuple(q_names),
                       tuple(dict.fromkeys(joints)))


def preferred(model: pin.Model, names: Sequence[str], act_v: np.ndarray) -> np.ndarray:
    """Velocity indices of the joints ``names`` the user wants independent (unactuated, 1-dof or nq = nv)."""
    if isinstance(names, str):
        raise MechanismError(f"independent_joints must be a list of joint names, got {shown(names)}")
    out = []
    for name in names:
        j = model.joints[joint_id(model, name, "independent joint")]
        if j.nq != j.nv and j.nv != 1:
            raise MechanismError(f"independent joint {name!r}: only 1-dof joints or joints with nq = nv")
        if j.idx_v in act_v:
            raise MechanismError(f"independent joint {name!r} is actuated (actuated joints are independent anyway)")
        out += range(j.idx_v, j.idx_v + j.nv)
    return np.array(out, dtype=int)


def blocks(model: pin.Model, jid: int) -> list[range]:
    """Velocity-index blocks of joint ``jid`` (nq != nv) that are dependent or independent as a whole: a free
    flyer's translation and rotation, a ball's rotation."""
    j = model.joints[jid]
    if j.nv == 6 and j.nq == 7:
        return [range(j.idx_v, j.idx_v + 3), range(j.idx_v + 3, j.idx_v + 6)]
    return [range(j.idx_v, j.idx_v + j.nv)]


def _block_positions(model: pin.Model, jid: int, k: int) -> range | None:
    """Slots (in the joint's configuration) of the block starting at velocity component ``k``, else None."""
    j = model.joints[jid]
    if j.nv == 6 and j.nq == 7:
        return {0: range(0, 3), 3: range(3, 7)}.get(k)
    return range(j.nq) if k == 0 else None


def split_blocks(Jk: np.ndarray, seen: list[list[int]], rank) -> tuple[list[int], list[list[int]]]:
    """(dependent velocities, released blocks) of the blocks ``seen`` by the closures (columns of the kept rows
    ``Jk``): a block is dependent when its columns add their full count to the rank (``rank(A)``) of those
    taken before it; otherwise it has free motion inside it and is independent as a whole."""
    forced: list[int] = []
    released: list[list[int]] = []
    for block in seen:
        if rank(Jk[:, forced + block]) == len(forced) + len(block):
            forced += block
        else:
            released.append(block)
    return forced, released

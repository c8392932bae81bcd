r"""Where the mass of each body is: the dependent positions every engine compares, whatever its joint angles.

The joint angles of an assembled mechanism are not unique (whole turns, the two solutions of a
three-hinge ball, a massless link's flip), the distribution of its mass is: per body with a
non-zero mass that hangs on a dependent joint, its centre of mass :math:`c` (m) and its rotational
inertia about :math:`c` in world axes per unit mass :math:`K = R I_c R^T / m` (m^2).
"""

from __future__ import annotations

import numpy as np


def placement_layout(model, ind_q: np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """(labels, joint ids) of the bodies compared as ``dependent_positions`` of a Pinocchio ``model`` whose
    independent positions are ``ind_q``: every body with a non-zero mass whose support holds a joint with a
    dependent position; per body ``BODY_cx``, ``_cy``, ``_cz`` (m) and ``BODY_kxx``, ``_kyy``, ``_kzz``,
    ``_kxy``, ``_kxz``, ``_kyz`` (m^2), see :func:`body_placements`."""
    ind = {int(k) for k in ind_q}

    def dependent(j):
        jm = model.joints[j]
        return any(k not in ind for k in range(jm.idx_q, jm.idx_q + jm.nq))

    joints = [j for j in range(1, model.njoints)
              if model.inertias[j].mass > 0 and any(dependent(s) for s in model.supports[j] if s > 0)]
    parts = ("cx", "cy", "cz", "kxx", "kyy", "kzz", "kxy", "kxz", "kyz")
    return tuple(f"{model.names[j]}_{p}" for j in joints for p in parts), np.array(joints, dtype=int)


def positions_layout(mech) -> tuple[tuple[str, ...], np.ndarray]:
    """:func:`placement_layout` of a mechanism ``mech`` (its tree and independent positions)."""
    return placement_layout(mech.physics.model, mech.split.ind_q)


def body_placements(model, q: np.ndarray, joints: np.ndarray) -> np.ndarray:
    r"""(n, 9 len(joints)) where the mass of each body of ``joints`` is at configurations ``q`` (n, nq) of a
    Pinocchio ``model`` (``pin.forwardKinematics``): its centre of mass :math:`c` in the world (m) and its
    rotational inertia about :math:`c` in world axes per unit mass, :math:`K = R I_c R^T / m` (m^2; xx yy zz
    xy xz yz). Two configurations with the same :math:`c, K` for every body are the same for the dynamics:
    joint angles whole turns apart, the two solutions of a three-hinge ball, or the half turn of a rod about
    its axis of symmetry compare equal, while any motion of a body's mass does not."""
    import pinocchio as pin

    data = model.createData()
    ids = [int(j) for j in joints]
    out = np.empty((len(q), 9 * len(ids)))
    upper = ([0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2])
    for k, x in enumerate(np.asarray(q, dtype=float)):
        pin.forwardKinematics(model, data, x)
        for b, j in enumerate(ids):
            inertia, placement = model.inertias[j], data.oMi[j]
            R = placement.rotation
            out[k, 9 * b : 9 * b + 3] = placement.act(inertia.lever)
            out[k, 9 * b + 3 : 9 * b + 9] = (R @ inertia.inertia @ R.T / inertia.mass)[upper]
    return out

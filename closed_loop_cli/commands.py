r"""The sub-commands of ``closed-loop``: ``info``, ``inverse-dynamics``, ``forward-dynamics``.

Coordinates are named by joint: a 1-dof joint ``J`` gives the columns ``q_J`` (m or rad),
``dq_J`` (m/s or rad/s), ``ddq_J`` (m/s^2 or rad/s^2), ``tau_J`` (N or N m); a joint with
several coordinates gives ``J_0``, ``J_1``, ... (a free flyer: position x y z and quaternion
x y z w, then velocities in its own frame, Pinocchio's convention).
"""

from __future__ import annotations

import json

import numpy as np

import closed_loop

from .files import check_output, read_table, table_text, write_atomically


def load(args) -> closed_loop.ClosedLoopMechanism:
    return closed_loop.load_path(args.model, args.loops)


def info(args) -> int:
    """Print the structure of the mechanism; with ``--json``, write it as JSON too."""
    out = None if args.json is None else check_output(args.json, args.force)
    mech = load(args)
    d = mech.describe()
    lines = [
        f"model: {args.model}",
        f"joints ({len(d['joints'])}): {', '.join(d['joints'])}",
        f"actuated ({len(d['actuated'])}): {', '.join(d['actuated']) or '-'}",
        f"independent coordinates ({len(d['independent'])}): {', '.join(d['independent'])}",
        f"free joints ({len(d['free'])}): {', '.join(d['free']) or '-'}",
        (f"closures: {len(d['closures'])}, {d['closure_rows']} rows, rank {d['rank']}, "
         f"{d['redundant_rows']} redundant rows dropped"),
        f"residual at the assembled reference: {d['residual_at_reference']:.3g} m or rad",
        f"gravity: {d['gravity']} m/s^2",
    ]
    print("\n".join(lines))
    if out is not None:
        write_atomically(out, json.dumps(d, indent=2) + "\n")
    return 0


def _columns(prefix: str, names) -> list[str]:
    return [f"{prefix}_{n}" for n in names]


def _state(mech, table: dict[str, np.ndarray]):
    qi = np.column_stack([table[c] for c in _columns("q", mech.independent_q_names)])
    dqi = np.column_stack([table[c] for c in _columns("dq", mech.independent_coordinates)])
    return qi, dqi


def _actuated_names(mech) -> list[str]:
    """Names of the actuated velocity coordinates (the first na independent ones)."""
    return list(mech.independent_coordinates[: mech.na])


def inverse_dynamics(args) -> int:
    """tau_J for every independent coordinate from q_J, dq_J, ddq_J."""
    out = check_output(args.output, args.force)
    mech = load(args)
    ddq = _columns("ddq", mech.independent_coordinates)
    needed = _columns("q", mech.independent_q_names) + _columns("dq", mech.independent_coordinates) + ddq
    table = read_table(args.input, needed)
    qi, dqi = _state(mech, table)
    ddqi = np.column_stack([table[c] for c in ddq])
    tau, _ = mech.inverse_dynamics_independent(qi, dqi, ddqi, method="tangent")
    write_atomically(out, table_text(dict(zip(_columns("tau", mech.independent_coordinates), tau.T))))
    return 0


def forward_dynamics(args) -> int:
    """ddq_J for every independent coordinate from q_J, dq_J and tau_J of every actuated coordinate."""
    out = check_output(args.output, args.force)
    mech = load(args)
    tau_cols = _columns("tau", _actuated_names(mech))
    needed = _columns("q", mech.independent_q_names) + _columns("dq", mech.independent_coordinates) + tau_cols
    table = read_table(args.input, needed)
    qi, dqi = _state(mech, table)
    tau = np.column_stack([table[c] for c in tau_cols]) if tau_cols else np.zeros((len(qi), 0))
    a, _ = mech.forward_dynamics_independent(qi, dqi, tau)
    write_atomically(out, table_text(dict(zip(_columns("ddq", mech.independent_coordinates), a[:, mech.ind_v].T))))
    return 0

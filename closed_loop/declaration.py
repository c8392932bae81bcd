r"""From a mechanism's declaration to the frozen records its operations read (:mod:`.records`).

:class:`~closed_loop.mechanism.ClosedLoopMechanism` checks what it is given and builds, once,

* :class:`~.records.Physics` (the tree with gravity, :func:`tree`; its closure kernels, springs and
  damping: :func:`physics`);
* :class:`~.records.Numerics` (the tolerances, each closure row's scale: :func:`numerics`);
* :class:`~.records.Split` (the structure decided at the reference: :func:`decide`, from
  :mod:`.reference` and :mod:`.structure`), with the actuated velocities of :func:`actuation`.

Units: m, rad, m/s^2 (gravity), N s/m or N m s/rad (damping).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from closed_loop import coordinates, reference, structure
from closed_loop.closures import Closure, FrameClosure, MaskedClosure, PointClosure
from closed_loop.constraint_stack import ConstraintStack
from closed_loop.couplings import Coupling
from closed_loop.errors import AssemblyError, MechanismError, shown
from closed_loop.linalg import ClosureLayout
from closed_loop.records import Numerics, Physics, Split
from closed_loop.springs import JointDamper, JointSpring, SpringSet, damping_vector, joint_id


def tree(model: pin.Model, gravity) -> tuple[pin.Model, pin.Data]:
    """A checked copy of the tree ``model`` and its data, gravity set from ``gravity`` (3 numbers, m/s^2) when
    given; a :class:`MechanismError` for a bad tree."""
    model = pin.Model(model)
    if gravity is not None:
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise MechanismError(f"gravity must be 3 finite numbers (m/s^2), got {shown(gravity)}")
        model.gravity = pin.Motion(g, np.zeros(3))
    data = model.createData()
    if not model.check(data):
        raise MechanismError("the Pinocchio model fails model.check(data) (joint ordering?)")
    if model.nv == 0:  # refused before any linear algebra sees an empty system
        raise MechanismError("the tree has no movable joint (every joint is fixed): there is nothing to move")
    return model, data


def check_positive(**values) -> None:
    """A :class:`MechanismError` naming the first of ``values`` that is not a positive finite number."""
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and value > 0 and np.isfinite(value)):
            raise MechanismError(f"{name} must be a positive number, got {shown(value)}")


def physics(model: pin.Model, data: pin.Data, closures: Sequence[Closure], springs: Sequence[JointSpring],
            dampers: Sequence[JointDamper], tendons: Sequence = ()) -> Physics:
    """The :class:`~.records.Physics` of the checked tree closed by ``closures`` (couplings included), with the
    springs and dampers of the joints and of the fixed ``tendons`` (:mod:`.tendons`)."""
    for c in closures:
        if not isinstance(c, (PointClosure, FrameClosure, MaskedClosure, Coupling)):
            raise MechanismError(f"closure {c!r} is not a PointClosure, FrameClosure, MaskedClosure or Coupling")
    stack = ConstraintStack(model, data, [c.build(model) for c in closures])
    spring_set = SpringSet(model, springs, tendons)
    damping = checked_damping(model, damping_vector(model, dampers))
    # damped: any viscous damping, of a joint or of a fixed tendon (springs.damping_matrix)
    return Physics(model, data, stack, spring_set, damping,
                   bool(np.any(damping)) or spring_set.damping_matrix is not None)


def checked_damping(model: pin.Model, d) -> np.ndarray:
    """``d`` checked as viscous damping (nv,) >= 0, N s/m or N m s/rad, as a read-only copy."""
    d = np.array(d, dtype=float)
    if d.shape != (model.nv,) or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise MechanismError(f"damping must be {model.nv} finite numbers >= 0 (N s/m or N m s/rad)")
    d.flags.writeable = False  # set the whole vector, so that `damped` stays right
    return d


def numerics(closures: Sequence[Closure], tolerance, max_iterations, rcond_min, rank_rtol,
             redundant_tolerance) -> Numerics:
    """The :class:`~.records.Numerics` (``row_scale`` is set once the kept rows are known, :func:`decide`)."""
    scale = []
    for c in closures:  # per closure row: its tolerance divided by the mechanism's
        lin = tolerance if c.tolerance is None else c.tolerance
        ang = tolerance if c.angular_tolerance is None else c.angular_tolerance
        scale += [ang if a else lin for a in c.angular_rows]
    scale = np.array(scale) / tolerance
    return Numerics(float(tolerance), int(max_iterations), float(rcond_min), float(rank_rtol),
                    float(redundant_tolerance), None if np.all(scale == 1.0) else scale, None,
                    pin.ProximalSettings(1e-14, 1e-14, 1e-10, 100))


def actuation(model: pin.Model, names: Sequence[str]) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """(actuated joint names, their positions in ``q`` (an unbounded revolute: its cos slot), their velocities)."""
    if isinstance(names, str):
        raise MechanismError(f"actuated_joints must be a list of joint names, got {shown(names)}")
    act_q, act_v = [], []
    for name in names:
        joint = model.joints[joint_id(model, name, "actuated joint")]
        if joint.nq != joint.nv and joint.nv != 1:
            raise MechanismError(
                f"actuated joint {name!r}: only 1-dof joints or joints with nq = nv (no quaternion) can be actuated"
            )
        if joint.idx_v in act_v:
            raise MechanismError(f"actuated joint {name!r} is listed twice")
        act_q += range(joint.idx_q, joint.idx_q + joint.nv)
        act_v += range(joint.idx_v, joint.idx_v + joint.nv)
    return tuple(names), np.array(act_q, dtype=int), np.array(act_v, dtype=int)


def leaders(closures: Sequence[Closure]) -> dict[str, list[tuple[str, Coupling]]]:
    """{follower joint: [(leader joint, coupling)]} of the couplings between two single joints (a URDF ``<mimic>``,
    a sidecar ``type = "coupling"``, an MJCF joint equality: its ``joint1`` follows its ``joint2``)."""
    out: dict[str, list[tuple[str, Coupling]]] = {}
    for c in closures:
        if isinstance(c, Coupling) and c.leader is not None and len(c.follower) == 1 and len(c.leader) == 1:
            out.setdefault(c.follower[0][0], []).append((c.leader[0][0], c))
    return out


def _leading(joint: str, led: dict, chosen) -> str | None:
    """The first joint of ``chosen`` met walking from ``joint`` up its chain of couplings (``led``, :func:`leaders`;
    ``joint`` itself excluded), else None; the root of the chain when ``chosen`` is None."""
    seen, todo, root = {joint}, [joint], None
    while todo:
        for leader, _ in led.get(todo.pop(0), ()):
            if leader in seen:
                continue
            if chosen is not None and leader in chosen:
                return leader
            seen.add(leader)
            todo.append(leader)
            root = leader if leader not in led else root
    return root if chosen is None else None


def coupled_motors(closures: Sequence[Closure], names: Sequence[str]) -> tuple[list[str], str | None]:
    r"""(``names`` without the actuated coupling followers whose leader is actuated too, the notice that says so).

    A coupling's follower :math:`q_b = p(q_a)` is moved by its leader; when the leader (following the chain of
    couplings) is actuated, a motor on the follower adds nothing to the leader's: both act on the one coordinate
    :math:`q_a` (the follower's force :math:`\tau_b` reaches it as :math:`p'(q_a)\,\tau_b`), and inverse
    dynamics cannot split that coordinate's force between two motors. Such a follower is left out of the
    actuated joints, its motor's force with it (one notice line names the followers and their leaders)."""
    if isinstance(names, str):
        raise MechanismError(f"actuated_joints must be a list of joint names, got {shown(names)}")
    led = leaders(closures)
    kept = list(names)
    if not all(isinstance(n, str) for n in names) or len(set(names)) < len(kept):
        return kept, None  # refused by actuation() in its own words
    for name in names:  # in order: a chain's first actuated joint from the top stays (a cycle keeps one)
        if name in led and _leading(name, led, set(kept) - {name}) is not None:
            kept.remove(name)
    dropped = [n for n in names if n not in kept]
    if not dropped:
        return kept, None
    groups: dict[str, list[str]] = {}
    for name in dropped:
        groups.setdefault(_leading(name, led, set(kept)), []).append(name)
    said = "; ".join(f"{', '.join(fs)} (leader {leader})" for leader, fs in groups.items())
    return kept, (f"actuated joint(s) that follow an actuated leader through a coupling, left out of the actuated "
                  f"joints: {said}. Their motors' force is left out: it acts through the coupling on the leader's "
                  "coordinate, and inverse dynamics cannot split one coordinate's force between two motors")


def follower_hint(closures: Sequence[Closure], names: Sequence[str]) -> str | None:
    """What to declare instead when the actuated joints include coupling followers whose leaders (their chains'
    roots) are not actuated, e.g. ``"declare the leader x actuated instead of its mimic follower y"``, or joints a
    coupling holds; None when they include neither."""
    led = leaders(closures)
    groups: dict[str, list[tuple[str, Coupling]]] = {}
    for name in names:
        if name in led:
            root = _leading(name, led, None) or led[name][0][0]  # a cycle of couplings: its first leader
            groups.setdefault(root, []).append((name, led[name][0][1]))
    parts = []
    for leader, followers in groups.items():
        kind = "mimic follower" if all(c.name.startswith("mimic ") for _, c in followers) else "coupling follower"
        parts.append(f"declare the leader {leader} actuated instead of its {kind}{'s' if len(followers) > 1 else ''} "
                     + ", ".join(f for f, _ in followers))
    parts += [f"{c.follower[0][0]} is held by its coupling {c.name!r}: leave it out of the actuated joints"
              for c in closures if isinstance(c, Coupling) and c.leader is None and len(c.follower) == 1
              and c.follower[0][0] in names]
    return "; ".join(parts) or None


class Decided(NamedTuple):
    """What :func:`decide` finds at the reference: the split, the numerics with their kept rows' scale, the
    structure (:class:`~.structure.Structure`), the independent coordinates (:func:`.coordinates.independent`),
    the reference configuration as given (normalized) and its least-squares assembly."""

    split: Split
    numerics: Numerics
    structure: structure.Structure
    coordinates: coordinates.Independent
    q0: np.ndarray
    q_ls: np.ndarray


def decide(mech, q_reference, act_v: np.ndarray, prefer_v: np.ndarray) -> Decided:
    """Assemble the reference in least squares, find the structure there (the :class:`~.records.Split`), and keep
    its rows in the closure kernels (:mod:`.reference`). Reads ``mech.physics`` and ``mech.numerics``."""
    model, stack = mech.physics.model, mech.physics.stack
    q0 = reference.configuration(model, q_reference)
    q_ls, s = reference.structure(mech, q0, act_v, prefer_v)
    stack.keep(s.rows)
    if structure.inconsistent(s) and mech.numerics.all_row_scale is None:
        stack.project(s.rows)  # numerically over-constrained: no dependence on the rows dropped
    all_scale = mech.numerics.all_row_scale
    numbers = replace(mech.numerics, row_scale=None if all_scale is None else all_scale[s.rows])
    c = coordinates.independent(model, s.independent_v)
    ni = s.independent_v.size
    for index in (act_v, s.independent_v, c.ind_q, s.dependent_v, s.rows):
        index.flags.writeable = False  # decided once, at the reference
    split = Split(
        nq=model.nq, nv=model.nv, na=act_v.size, nc=stack.nc, ni=ni, rank=s.rank, act_v=act_v,
        ind_v=s.independent_v, ind_q=c.ind_q, dep_v=s.dependent_v, kept_rows=s.rows,
        layout=ClosureLayout(model.nv, s.independent_v, s.rank),
        # positions and velocities alike (no quaternion, no unbounded revolute): q[ind_q] = qi directly
        euclidean_independent=c.ind_q.size == ni and not c.angles,
        rigid_constraints=reference.rigid_constraints(model, mech.physics.data, stack, s.rank),
    )
    return Decided(split, numbers, s, c, q0, q_ls)


def assemble_reference(mech, d: Decided):
    """The reference assembled exactly at its own independent coordinates, from the configuration given, else
    from its least-squares assembly (:func:`.reference.assemble`); an :class:`AssemblyError` when neither closes."""
    try:
        try:
            return reference.assemble(mech, d.q0)
        except AssemblyError:
            return reference.assemble(mech, d.q_ls)
    except AssemblyError as exc:
        raise AssemblyError(f"the reference configuration cannot be assembled: {exc}", reason=exc.reason,
                            residual=exc.residual) from None

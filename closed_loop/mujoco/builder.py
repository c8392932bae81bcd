r"""A MuJoCo model (``mujoco.MjSpec``) of a :class:`closed_loop.ClosedLoopMechanism`.

The tree is copied joint by joint from the mechanism's ``pin.Model``: one MuJoCo
body per Pinocchio joint, placed at the joint placement (so the body frame *is*
the Pinocchio joint frame), with the joint at the body origin and the body's
mass, COM and full inertia tensor about the COM (``model.inertias``; Pinocchio
has already merged fixed links into it). Supported joints:

================================== ========================== ====================================
Pinocchio                          MuJoCo                     coordinates (:mod:`.coordinates`)
================================== ========================== ====================================
RX/RY/RZ, RevoluteUnaligned        hinge on the axis          equal
PX/PY/PZ, PrismaticUnaligned       slide on the axis          equal
Spherical                          ball                       quaternion x,y,z,w -> w,x,y,z
FreeFlyer (parent = universe)      free (child of the world)  pose, linear velocity in world axes
================================== ========================== ====================================

Others (unbounded revolutes, planar, composite, a free flyer below another joint,
which MuJoCo refuses) raise a :class:`~.errors.MujocoError`. The inertia tensor is
given to MuJoCo in principal axes (``numpy.linalg.eigh`` -> ``inertia`` + ``iquat``):
``MjSpec.fullinertia`` was found to drop the principal-axes rotation in MuJoCo 4.1.
MuJoCo refuses a moving body of zero mass; such a body gets the placeholder
:data:`PLACEHOLDER_MASS` kg and :data:`PLACEHOLDER_INERTIA` kg m^2 (listed in
``MujocoMechanism.compiled.placeholders``). The mass matrix and the bias forces are linear in the body
inertias, so with a twin model whose placeholders weigh twice as much (:func:`doubled_placeholders`)
:math:`f_0 = 2 f(\epsilon) - f(2\epsilon)` is exactly the massless value (up to rounding): the
MuJoCo dynamics use that, and no placeholder changes a result.

Closures become *site*-based equalities (a body-based ``connect`` takes its anchor
at ``qpos0``): a site at each closure frame (``frame.placement`` in its parent
joint's body), :class:`~closed_loop.PointClosure` -> ``connect``,
:class:`~closed_loop.FrameClosure` -> ``weld`` (torquescale 1). A closure with a
``mask`` attribute (6 booleans, linear then angular, in ``frame_a`` axes) is accepted when
it selects all six axes (weld), exactly the three linear ones (connect), or the three
linear ones and two angular ones (a revolute closure about the remaining ``frame_a`` axis
:math:`u`: two connects, at the frame origins and at points :data:`AXIS_OFFSET` m along
:math:`u` in each frame, which coincide exactly when the origins do and :math:`R_b u = R_a u`;
6 rows of rank 5, the same constraint manifold); other masks have no MuJoCo equality and
are refused with a one-line :class:`~.errors.MujocoError`. Couplings (joint-space rows) become joint or
tendon equalities and the mechanism's fixed tendons MuJoCo tendons (:mod:`.couplings`), after the site
equalities.
A hinge or slide gets ``ref`` = its coordinate in ``mech.q_reference`` and its body the placement
of that reference (MuJoCo moves a joint by :math:`q_{pos} - ref`), a free body the reference pose: the
bodies move exactly as in Pinocchio (``qpos`` = ``q`` for hinges and slides) and MuJoCo's ``qpos0`` is
the mechanism's reference, as when the mechanism was read from an MJCF file with ``ref``.
Springs :math:`-k (q - q_0)` are joint ``stiffness`` (first of MuJoCo 4's three
coefficients, the linear one) and ``springref``; ``mech.physics.damping`` (nv,) as joint damping; one motor (gear 1, unlimited) per actuated
joint, in the order of ``mech.actuated_joints``; gravity ``mech.physics.model.gravity.linear``.
``model.armature`` (nv,) as joint armature (MuJoCo adds it to the diagonal of its mass matrix, as
Pinocchio does; one value per joint). Joint limits and contacts are off, friction loss zero, the Jacobian
dense, the integrator RK4, the compiler's angles radians (``MjSpec`` defaults to degrees,
which silently turns a hinge ``springref`` in rad into degrees).
"""

from __future__ import annotations

import copy
import logging

import mujoco
import numpy as np
import pinocchio as pin

from closed_loop import FrameClosure, PointClosure, find_frame

from closed_loop.couplings import Coupling
from closed_loop.mujoco.couplings import add_coupling, add_tendons
from closed_loop.mujoco.errors import MujocoError
from closed_loop.mujoco.settings import ConstraintSettings

log = logging.getLogger(__name__)

PLACEHOLDER_MASS = 1e-12  #: kg, given to massless moving bodies (MuJoCo refuses mass 0)
PLACEHOLDER_INERTIA = 1e-14  #: kg m^2, principal moments of the placeholder

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
_ALL = (True,) * 6
AXIS_OFFSET = 0.1  #: m, the second site pair of a revolute (masked) closure, along its axis
_LINEAR = (True,) * 3 + (False,) * 3


def joint_kind(joint: pin.JointModel) -> tuple[str, tuple[float, float, float] | None]:
    """("hinge" | "slide" | "ball" | "free", axis or None) of a Pinocchio joint, or a MujocoError."""
    name = joint.shortname()
    for prefix, kind in (("JointModelR", "hinge"), ("JointModelP", "slide")):
        if name in (prefix + "X", prefix + "Y", prefix + "Z"):
            return kind, _AXES[name[-1]]
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = np.asarray(joint.extract().axis, dtype=float)
        return ("hinge" if "Revolute" in name else "slide"), tuple(axis / np.linalg.norm(axis))
    if name == "JointModelSpherical":
        return "ball", None
    if name == "JointModelFreeFlyer":
        return "free", None
    raise MujocoError(f"joint type {name} has no MuJoCo counterpart here (hinge, slide, ball, free only)")


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _inertial(body, inertia: pin.Inertia, name: str, placeholders: list[str], quiet: bool = False) -> None:
    body.explicitinertial = True
    mass = float(inertia.mass)
    if mass <= 0.0:
        placeholders.append(name)
        if not quiet:
            log.warning("body %s is massless: MuJoCo placeholder %g kg", name, PLACEHOLDER_MASS)
        body.mass, body.ipos, body.inertia = PLACEHOLDER_MASS, [0.0, 0.0, 0.0], [PLACEHOLDER_INERTIA] * 3
        return
    moments, axes = np.linalg.eigh(np.asarray(inertia.inertia, dtype=float))
    if np.linalg.det(axes) < 0.0:
        axes[:, 0] *= -1.0
    body.mass = mass
    body.ipos = np.asarray(inertia.lever, dtype=float)
    body.inertia = np.maximum(moments, PLACEHOLDER_INERTIA)
    body.iquat = _quat(axes)


def doubled_placeholders(model: mujoco.MjModel, bodies: list[str]) -> mujoco.MjModel | None:
    """A copy of ``model`` whose placeholder ``bodies`` weigh twice as much (None when there are none)."""
    if not bodies:
        return None
    twin = copy.copy(model)
    for name in bodies:
        b = mujoco.mj_name2id(twin, mujoco.mjtObj.mjOBJ_BODY, name)
        twin.body_mass[b] *= 2.0
        twin.body_inertia[b] *= 2.0
    return twin


def carrier(closure) -> tuple[list[int], int | None]:
    """(free linear axes, free angular axis or None) of a masked closure that no equality expresses alone: the
    massless slides (along those ``frame_a`` axes) and hinge that carry its ``frame_a`` site (:func:`build_spec`);
    ([], None) when a connect, a weld or a pair of connects expresses it (:func:`equalities`)."""
    mask = getattr(closure, "mask", None)
    if mask is None:
        return [], None
    mask = tuple(bool(m) for m in mask)
    lin, ang = mask[:3], mask[3:]
    if all(lin) or sum(ang) == 1:
        return [], None
    return [k for k in range(3) if not lin[k]], (ang.index(False) if sum(ang) == 2 else None)


def equalities(closure) -> list[tuple[mujoco.mjtEq, np.ndarray]]:
    """The MuJoCo equalities of one closure: (kind, offset (3,) of both sites along ``frame_a``'s axes, m)."""
    origin = np.zeros(3)
    mask = getattr(closure, "mask", None)
    where = f"{closure.kind} closure {closure.frame_a!r}-{closure.frame_b!r}"
    if mask is not None:
        mask = tuple(bool(m) for m in mask)
        slides, hinge = carrier(closure)
        if slides:  # frame_a's site carried by massless slides (and a hinge): a connect or a weld closes the rest
            if not any(mask[3:]):
                return [(mujoco.mjtEq.mjEQ_CONNECT, origin)]
            return [(mujoco.mjtEq.mjEQ_WELD, origin)]
        if mask == _LINEAR:
            return [(mujoco.mjtEq.mjEQ_CONNECT, origin)]
        if mask == _ALL:
            return [(mujoco.mjtEq.mjEQ_WELD, origin)]
        if mask[:3] == (True,) * 3 and sum(mask[3:]) == 2:  # a revolute closure about the free angular axis
            axis = np.eye(3)[mask[3:].index(False)] * AXIS_OFFSET
            return [(mujoco.mjtEq.mjEQ_CONNECT, origin), (mujoco.mjtEq.mjEQ_CONNECT, axis)]
        raise MujocoError(f"{where}: mask {list(mask)} has no MuJoCo equality (MuJoCo closes all six axes, "
                          "the three linear ones, or the three linear and two angular ones, through massless "
                          "slides for free linear axes; one angular axis alone is no joint)")
    if isinstance(closure, PointClosure):
        return [(mujoco.mjtEq.mjEQ_CONNECT, origin)]
    if isinstance(closure, FrameClosure):
        return [(mujoco.mjtEq.mjEQ_WELD, origin)]
    raise MujocoError(f"closure {closure!r} is neither a PointClosure nor a FrameClosure")


def _carried_site(spec_body, closure, i: int, placement: pin.SE3, placeholders: list[str]) -> tuple[str, int]:
    """The site of ``frame_a`` (at ``placement`` in ``spec_body``) on a chain of massless bodies: one slide per free
    linear axis, then a hinge about the free angular axis (:func:`carrier`), all in ``frame_a``'s axes with
    ``ref`` 0 (qpos0: the frames as placed). (site name, number of dofs added)."""
    slides, hinge = carrier(closure)
    body, added = spec_body, 0
    axes = [("slide", k) for k in slides] + ([("hinge", hinge)] if hinge is not None else [])
    for n, (kind, k) in enumerate(axes):
        name = f"closure_{i}_carrier_{n}"
        first = n == 0
        body = body.add_body(name=name, pos=placement.translation if first else [0.0, 0.0, 0.0],
                             quat=_quat(placement.rotation) if first else [1.0, 0.0, 0.0, 0.0])
        _inertial(body, pin.Inertia.Zero(), name, placeholders, quiet=True)
        joint = body.add_joint(name=name, type=getattr(mujoco.mjtJoint, f"mjJNT_{kind.upper()}"))
        joint.axis = np.eye(3)[k]
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        added += 1
    site = f"{closure.frame_a}@closure_{i}_carrier"
    body.add_site(name=site, pos=[0.0, 0.0, 0.0], quat=[1.0, 0.0, 0.0, 0.0])
    return site, added


def _equality_kind(closure) -> mujoco.mjtEq:
    """The kind of the first equality of ``closure`` (see :func:`equalities`)."""
    return equalities(closure)[0][0]


def build_spec(mech, settings: ConstraintSettings) -> tuple[mujoco.MjSpec, list[str], list[tuple[str, str]], int]:
    """(spec, placeholder bodies, site names (a, b) per equality, dofs added by carriers) of ``mech`` (a
    ClosedLoopMechanism)."""
    model = mech.physics.model
    spec = mujoco.MjSpec()
    spec.modelname = "closed_loop"
    spec.compiler.degree = False  # MjSpec defaults to degrees: a hinge springref 1.2 would become 1.2 deg
    opt = spec.option
    opt.gravity = np.asarray(model.gravity.linear, dtype=float)
    opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_LIMIT
    opt.tolerance, opt.iterations = settings.solver_tolerance, settings.solver_iterations
    damping = mech.physics.damping  # (nv,), validated by closed_loop
    q_ref = getattr(mech, "q_reference", None)
    q_ref = pin.neutral(model) if q_ref is None else q_ref
    bodies = {0: spec.worldbody}
    placeholders: list[str] = []
    for j in range(1, model.njoints):
        joint, name, parent = model.joints[j], model.names[j], int(model.parents[j])
        kind, axis = joint_kind(joint)
        if kind == "free" and parent != 0:
            raise MujocoError(f"free-flyer joint {name!r} is below joint {model.names[parent]!r}: MuJoCo "
                              "accepts a free joint only on a child of the world")
        placement, ref = model.jointPlacements[j], q_ref[joint.idx_q : joint.idx_q + joint.nq]
        if kind == "hinge":  # MuJoCo turns the body by qpos - ref: drawn at the reference, qpos0 = q_reference
            placement = placement * pin.SE3(pin.AngleAxis(float(ref[0]), np.asarray(axis)).matrix(), np.zeros(3))
        elif kind == "slide":
            placement = placement * pin.SE3(np.eye(3), float(ref[0]) * np.asarray(axis))
        elif kind == "free":  # a free body's pos / quat are its qpos0
            placement = pin.XYZQUATToSE3(ref)
        body = bodies[parent].add_body(name=name, pos=placement.translation, quat=_quat(placement.rotation))
        bodies[j] = body
        _inertial(body, model.inertias[j], name, placeholders)
        d = damping[joint.idx_v : joint.idx_v + joint.nv]
        if np.ptp(d) > 0.0:
            raise MujocoError(f"joint {name!r}: MuJoCo has one damping per joint, got {d.tolist()}")
        if kind == "free":
            mj_joint = body.add_freejoint(name=name)
        else:
            mj_joint = body.add_joint(name=name, type=getattr(mujoco.mjtJoint, f"mjJNT_{kind.upper()}"))
            if axis is not None:
                mj_joint.axis = axis
                mj_joint.ref = float(ref[0])
        mj_joint.damping = [float(d[0]), 0.0, 0.0]
        armature = np.asarray(model.armature, dtype=float)[joint.idx_v : joint.idx_v + joint.nv]
        if np.ptp(armature) > 0.0:
            raise MujocoError(f"joint {name!r}: MuJoCo has one armature per joint, got {armature.tolist()}")
        mj_joint.armature = float(armature[0])
        mj_joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    for s in mech.physics.springs.springs:
        mj_joint = spec.joint(s.joint)
        mj_joint.stiffness = [float(s.stiffness), 0.0, 0.0]
        mj_joint.springref = float(s.rest)
    add_tendons(spec, getattr(mech, "tendons", ()))
    sites: set[str] = set()
    names: list[tuple[str, str]] = []
    carried = 0
    couplings = []
    for i, c in enumerate(mech.closures):
        if isinstance(c, Coupling):  # joint-space rows, written after the site equalities (.couplings)
            couplings.append((i, c))
            continue
        kinds = equalities(c)
        carried_site = None
        if carrier(c)[0]:
            frame = find_frame(model, c.frame_a, f"{c.kind} closure")
            carried_site, added = _carried_site(bodies[int(frame.parentJoint)], c, i, frame.placement, placeholders)
            carried += added
        for k, (kind, offset) in enumerate(kinds):
            pair = []
            for frame_name in (c.frame_a, c.frame_b):
                site = frame_name if not offset.any() else f"{frame_name}@closure_{i}_{k}"
                if carried_site is not None and frame_name == c.frame_a:
                    site = carried_site
                elif site not in sites:
                    frame = find_frame(model, frame_name, f"{c.kind} closure")
                    placement = frame.placement * pin.SE3(np.eye(3), offset)
                    sites.add(site)
                    bodies[int(frame.parentJoint)].add_site(name=site, pos=placement.translation,
                                                            quat=_quat(placement.rotation))
                pair.append(site)
            eq = spec.add_equality(name=f"closure_{i}" + (f"_{k}" if k else ""), type=kind,
                                   objtype=mujoco.mjtObj.mjOBJ_SITE)
            eq.name1, eq.name2 = pair
            eq.solref, eq.solimp = settings.solref, settings.solimp
            names.append((pair[0], pair[1]))
    for i, c in couplings:
        eq = add_coupling(spec, c, i, q_ref, lambda j: int(model.joints[model.getJointId(j)].idx_q))
        eq.solref, eq.solimp = settings.solref, settings.solimp
    for name in mech.actuated_joints:
        act = spec.add_actuator(name=f"motor_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.gear = [1.0, 0, 0, 0, 0, 0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return spec, placeholders, names, carried

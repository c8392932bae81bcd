r"""Load a closed-loop mechanism from an MJCF (MuJoCo XML) file, as MuJoCo's own compiler reads it.

The file goes through ``mujoco.MjSpec.from_file`` and ``MjSpec.compile``, so defaults and classes,
``childclass``, ``<include>``, ``<frame>``, ``<compiler angle eulerseq inertiafromgeom ...>`` and every
orientation form mean exactly what they mean in MuJoCo; the Pinocchio tree is then built from the
compiled ``mjModel``:

* **Bodies** (Pinocchio ``BODY`` frames, named by the body) with MuJoCo's compiled inertia
  (``body_mass``, ``body_ipos``, ``body_iquat``, ``body_inertia``: explicit ``<inertial>`` or, by default,
  from the geoms); **sites** (``OP_FRAME`` frames); a body, a site and a joint may share a name, the frame
  type tells them apart.
* **Joints** ``hinge``, ``slide``, ``ball``, ``free`` (several per body, in order, each about its ``pos``
  and ``axis``), with Pinocchio ``JOINT`` frames. MuJoCo moves a hinge by :math:`q - q_{ref}`, so the
  joint placement carries the rotation :math:`R(\text{axis}, -q_{ref})` (a slide the shift
  :math:`-q_{ref}\,\text{axis}`) and a joint coordinate :math:`q_J` *is* MuJoCo's ``qpos`` (rad or m):
  the body sits where the file draws it at :math:`q_J = q_{ref}`. ``armature`` -> ``model.armature``;
  ``stiffness`` / ``springref`` -> :class:`~closed_loop.springs.JointSpring` (rest in ``qpos``, as in
  MuJoCo); ``damping`` -> :class:`~closed_loop.springs.JointDamper`; ``range`` of a limited hinge or
  slide -> ``model.lower/upperPositionLimit`` (recorded, not enforced). Ball and free coordinates are
  Pinocchio's (x y z, then the quaternion x y z w; MuJoCo writes w x y z); free motion inside them (a
  ball-ended rod's spin, a body pinned inside its free joint) makes a block of them independent
  (:mod:`closed_loop.mujoco.coordinates`); where it cannot, rods and free bodies held at two points get
  followers (:mod:`.followers`). An unnamed joint is named after its body.
* ``<equality>`` ``connect`` -> :class:`~closed_loop.closures.PointClosure` and ``weld`` ->
  :class:`~closed_loop.closures.FrameClosure` between frames placed as MuJoCo's constraint does
  (body anchors from the compiled ``eq_data``, the second anchor or relative pose taken at ``qpos0``
  where the file leaves it out; site frames for site equalities); inactive ones are skipped.
* ``<actuator>`` with a joint transmission: the actuated joints (in order, once each), their
  ``gear`` in :attr:`MjcfReader.gears`; efforts are joint efforts (N m or N), gear included.
* Fixed tendons, actuators on them, ``<equality>`` ``joint`` and ``tendon`` (couplings): see
  :mod:`.mjcf_couplings`.
* ``<option gravity>`` (zero when the gravity flag is disabled) and the first ``<key qpos>`` (else
  ``qpos0``) as the reference configuration.

Ignored (they do not enter the smooth dynamics compared here): contacts, joint limits as forces and
friction loss (of joints and of tendons, each kind with a notice), sensors, visuals, actuator gains and
dynamics. Refused with one line: spatial tendons, flexes, an actuator transmission other than a
joint or a fixed tendon, an equality other than connect / weld / joint / tendon, a spring on a
ball or free joint, nonlinear stiffness or damping, gravity compensation, fluid forces
(``density`` / ``viscosity`` / ``wind``), a negative mass, and every error of MuJoCo's parser and
compiler (zero quaternion or axis, degenerate ``xyaxes``, unknown ``eulerseq``, non-positive-definite
``fullinertia``, a massless moving body ...). Mesh geoms of bodies whose inertia is explicit matter
to nothing read here, so they (and the files of meshes and textures) are dropped before compiling:
a model whose mesh files are missing loads as long as no moving body's inertia comes from a mesh (:mod:`.mjcf_compile`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from closed_loop.closures import FrameClosure, PointClosure
from closed_loop.errors import FreeJointError, MechanismError
from closed_loop.loaders.mjcf_compile import compile_with_spins
from closed_loop.mechanism import ClosedLoopMechanism
from closed_loop.loaders.mjcf_couplings import equality_coupling, read_tendons, tendon_actuator_joint
from closed_loop.mujoco.coordinates import body_name, joint_name
from closed_loop.springs import JointDamper, JointSpring

_JNT = mujoco.mjtJoint
_FINITE = ("body_pos", "body_quat", "body_mass", "body_inertia", "body_ipos", "body_iquat", "jnt_pos",
           "jnt_axis", "jnt_range", "jnt_stiffness", "qpos0", "qpos_spring", "dof_armature", "dof_damping",
           "site_pos", "site_quat", "eq_data", "actuator_gear", "key_qpos")


def load_mjcf(path: str | Path, **options: Any) -> ClosedLoopMechanism:
    """The mechanism of the MJCF file ``path``; ``options`` go to :class:`ClosedLoopMechanism`. Where a ball
    joint has free motion inside it that the other joints cannot hold (a rod with a ball at each end), the
    file is read again with a spin follower per rod (:mod:`.spin_rods`), the spins as independent coordinates."""
    try:
        return MjcfReader(path).mechanism(**options)
    except FreeJointError as exc:
        if "within a multi-dof joint" not in str(exc):
            raise
        reader = MjcfReader(path, spin_rods=True)
        if not reader.spins:
            raise
    options.setdefault("independent_joints", reader.spins)
    mech = reader.mechanism(**options)
    mech.spin_rods = tuple(reader.spins)
    return mech


class MjcfReader:
    """One MJCF file turned into a Pinocchio tree, closures, springs, dampers, actuators, gravity."""

    def __init__(self, path: str | Path, spin_rods: bool = False):
        self.path = Path(path)
        self.mj, self.spins = compile_with_spins(self.path, spin_rods)
        m = self.mj
        self._where = f"MJCF file '{self.path}'"
        self._check_compiled()
        self.model = pin.Model()
        self.model.name = m.names[: m.names.index(b"\0")].decode() if m.names else self.path.stem
        self.springs: list[JointSpring] = []
        self.dampers: list[JointDamper] = []
        self._joint_ids: list[int] = []  # Pinocchio joint id per MuJoCo joint
        #: what was left out as MuJoCo leaves it out, one sentence each (the command line prints them)
        self.notices: list[str] = []
        self._tree()
        self.notices.extend(self._left_out_of_joints())
        self.gravity = np.zeros(3) if m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY else np.array(m.opt.gravity)
        self._tendons = read_tendons(m, lambda j: self._name("joint", j), self._where)
        self.tendons = self._tendons.tendons
        self.notices.extend(self._tendons.notices)  # tendon limits and friction loss, left out as the joints' are
        self.actuated, self.gears = self._actuators()
        self.q0 = self.configuration(m.qpos0)
        self.q_reference = self.configuration(m.key_qpos[0]) if m.nkey else self.q0
        self.closures = self._equalities()

    # ------------------------------------------------------------- checks
    def _name(self, kind: str, i: int) -> str:
        """The MuJoCo name of element ``i``; an unnamed joint is named after its body (``body`` or ``body_k``
        for its k-th joint), any other unnamed element ``kind_i``."""
        if kind == "joint":
            return joint_name(self.mj, i)
        if kind == "body":
            return body_name(self.mj, i)
        return getattr(self.mj, kind)(i).name or f"{kind}_{i}"

    def _check_compiled(self) -> None:
        m, where = self.mj, self._where
        for field in _FINITE:
            a = np.asarray(getattr(m, field))
            bad = np.argwhere(~np.isfinite(a.reshape(a.shape[0], -1))) if a.size else ()
            if len(bad):
                kind = field.split("_")[0].replace("jnt", "joint").replace("dof", "joint").replace("qpos", "joint")
                i = int(bad[0][0])
                if field.startswith("dof"):
                    i = int(m.dof_jntid[i])
                elif field.startswith("qpos"):
                    i = int(np.searchsorted(m.jnt_qposadr, i, side="right") - 1)
                name = self._name(kind, i) if hasattr(m, kind) else f"{kind} {i}"
                raise MechanismError(f"{where}: {kind} {name!r}: {field.split('_', 1)[1]} is not finite")
        if not np.all(np.isfinite(m.opt.gravity)):
            raise MechanismError(f"{where}: <option gravity> is not finite")
        for b in range(1, m.nbody):
            I = m.body_inertia[b]
            if m.body_mass[b] < 0 or np.any(I < 0) or np.any(I.sum() - 2 * I < -1e-12 * I.sum()):
                raise MechanismError(f"{where}: body {self._name('body', b)!r}: mass {m.body_mass[b]:g} kg and principal "
                                     f"inertia {I.tolist()} kg m^2 are not physical (mass >= 0, A + B >= C)")
        refusals = [
            (np.any(m.jnt_stiffnesspoly), "nonlinear joint stiffness is not supported"),
            (np.any(m.dof_dampingpoly), "nonlinear joint damping is not supported"),
            (np.any(m.body_gravcomp), "gravity compensation (gravcomp) is not supported"),
            (m.opt.density or m.opt.viscosity or np.any(m.opt.wind), "fluid forces (option density / viscosity / wind) "
             "are not supported"),
        ]
        for bad, text in refusals:
            if bad:
                raise MechanismError(f"{where}: {text}")

    # ---------------------------------------------------------------- tree
    def _tree(self) -> None:
        """Bodies in MuJoCo's order (parents first): joints, inertia, frames. No recursion (any depth)."""
        m, model = self.mj, self.model
        self._joint_of_body = np.zeros(m.nbody, dtype=int)  # Pinocchio joint carrying each body
        self._here = [pin.SE3.Identity()] * m.nbody  # each body's frame in that joint's frame
        for b in range(1, m.nbody):
            p = int(m.body_parentid[b])
            parent, here = int(self._joint_of_body[p]), self._here[p] * _se3(m.body_quat[b], m.body_pos[b])
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                here, parent = self._joint(int(j), parent, here, p)
            q = m.body_iquat[b]
            R = pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()
            inertia = pin.Inertia(float(m.body_mass[b]), m.body_ipos[b], R @ np.diag(m.body_inertia[b]) @ R.T)
            model.appendBodyToJoint(parent, inertia, here)
            model.addFrame(pin.Frame(self._name("body", b), parent, here, pin.FrameType.BODY))
            self._joint_of_body[b], self._here[b] = parent, here
        for s in range(m.nsite):
            b = int(m.site_bodyid[s])
            placement = self._here[b] * _se3(m.site_quat[s], m.site_pos[s])
            model.addFrame(pin.Frame(self._name("site", s), int(self._joint_of_body[b]), placement, pin.FrameType.OP_FRAME))

    def _joint(self, j: int, parent: int, here: pin.SE3, parent_body: int) -> tuple[pin.SE3, int]:
        """Add MuJoCo joint ``j``: returns (the body frame in the new joint's frame, the new joint id)."""
        m, model = self.mj, self.model
        kind, name = int(m.jnt_type[j]), self._name("joint", j)
        iq, iv = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        anchor = pin.SE3(np.eye(3), m.jnt_pos[j])
        axis = np.array(m.jnt_axis[j])
        if kind == _JNT.mjJNT_FREE:
            if parent_body != 0 or parent != 0:
                raise MechanismError(f"{self._where}: joint {name!r}: a free joint must be on a child of the world")
            jmodel, placement, after = pin.JointModelFreeFlyer(), pin.SE3.Identity(), pin.SE3.Identity()
        elif kind == _JNT.mjJNT_BALL:
            jmodel, placement, after = pin.JointModelSpherical(), here * anchor, anchor.inverse()
        elif kind == _JNT.mjJNT_HINGE:
            shift = pin.SE3(pin.AngleAxis(-float(m.qpos0[iq]), axis).matrix(), np.zeros(3))
            jmodel, placement, after = pin.JointModelRevoluteUnaligned(axis), here * anchor * shift, anchor.inverse()
        else:
            shift = pin.SE3(np.eye(3), -float(m.qpos0[iq]) * axis)
            jmodel, placement, after = pin.JointModelPrismaticUnaligned(axis), here * shift, pin.SE3.Identity()
        jid = model.addJoint(parent, jmodel, placement, name)
        model.addJointFrame(jid)
        self._joint_ids.append(jid)
        jm = model.joints[jid]
        arm = model.armature.copy()
        arm[jm.idx_v : jm.idx_v + jm.nv] = m.dof_armature[iv : iv + jm.nv]
        model.armature = arm
        if m.jnt_limited[j] and kind in (_JNT.mjJNT_HINGE, _JNT.mjJNT_SLIDE):
            lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
            lo[jm.idx_q], hi[jm.idx_q] = m.jnt_range[j]
            model.lowerPositionLimit, model.upperPositionLimit = lo, hi
        k = float(m.jnt_stiffness[j])
        if k:
            if kind not in (_JNT.mjJNT_HINGE, _JNT.mjJNT_SLIDE):
                raise MechanismError(f"{self._where}: joint {name!r}: stiffness on a ball or free joint is not supported")
            self.springs.append(JointSpring(name, k, float(m.qpos_spring[iq])))
        self.dampers.append(JointDamper(name, float(m.dof_damping[iv])))
        return after, jid

    def _left_out_of_joints(self) -> list[str]:
        """One notice for the limited hinges and slides (their ``range`` recorded, not enforced) and one for the
        joints with a ``frictionloss`` (left out), each naming the first three (units: m or rad, N or N m)."""
        m, ranges, losses = self.mj, [], []
        for j in range(m.njnt):
            kind, name = int(m.jnt_type[j]), self._name("joint", j)
            slide = kind == _JNT.mjJNT_SLIDE
            if m.jnt_limited[j] and kind in (_JNT.mjJNT_HINGE, _JNT.mjJNT_SLIDE):
                ranges.append(f"{name} [{m.jnt_range[j, 0]:g}, {m.jnt_range[j, 1]:g}] {'m' if slide else 'rad'}")
            loss = float(np.max(m.dof_frictionloss[m.jnt_dofadr[j] : m.jnt_dofadr[j] + _nv(m, j)]))
            if loss:
                unit = "N" if slide else "N or N m" if kind == _JNT.mjJNT_FREE else "N m"
                losses.append(f"{name} {loss:g} {unit}")
        out = []
        for items, text in ((ranges, "the range of {n} joint(s) ({shown}) is recorded, not enforced (no limit "
                             "constraint is modelled)"),
                            (losses, "the frictionloss of {n} joint(s) ({shown}) is left out (no dry friction is "
                             "modelled)")):
            if items:
                out.append(text.format(n=len(items), shown=", ".join(items[:3]) + (", ..." if len(items) > 3 else "")))
        return out

    # ------------------------------------------------------------ the rest
    def configuration(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (nq,) of a MuJoCo ``qpos`` (nq,): hinge and slide values as they are,
        quaternions reordered from (w, x, y, z) to (x, y, z, w)."""
        m, q = self.mj, pin.neutral(self.model)
        for j, jid in enumerate(self._joint_ids):
            a, jm = int(m.jnt_qposadr[j]), self.model.joints[jid]
            x = np.asarray(qpos[a : a + jm.nq], dtype=float)
            if m.jnt_type[j] == _JNT.mjJNT_FREE:
                x = np.r_[x[:3], x[4:], x[3]]
            elif m.jnt_type[j] == _JNT.mjJNT_BALL:
                x = np.r_[x[1:], x[0]]
            q[jm.idx_q : jm.idx_q + jm.nq] = x
        return pin.normalize(self.model, q)

    def _actuators(self) -> tuple[list[str], dict[str, float]]:
        m, names, gears = self.mj, [], {}
        self.transmissions: dict[str, tuple[str, str]] = {}  # actuator -> (its tendon, the joint it drives)
        for a in range(m.nu):
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON:  # see closed_loop.loaders.mjcf_couplings
                tendon = self.tendons[int(m.actuator_trnid[a, 0])]
                joint = tendon_actuator_joint(m, tendon, names, f"{self._where}: actuator {self._name('actuator', a)!r}")
                self.transmissions[self._name("actuator", a)] = (tendon.name, joint)
            elif m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
                raise MechanismError(f"{self._where}: actuator {self._name('actuator', a)!r}: only a joint or a fixed "
                                     "tendon transmission is supported")
            else:
                joint = self._name("joint", int(m.actuator_trnid[a, 0]))
            gears[self._name("actuator", a)] = float(m.actuator_gear[a, 0])
            if joint not in names:
                names.append(joint)
        return names, gears

    def _equalities(self) -> list:
        m, model, closures = self.mj, self.model, []
        for e in range(m.neq):
            if self._skipped_equality(e):
                continue
            kind, data, label = int(m.eq_type[e]), m.eq_data[e], self._name("eq", e)
            if kind in (mujoco.mjtEq.mjEQ_JOINT, mujoco.mjtEq.mjEQ_TENDON):  # see closed_loop.loaders.mjcf_couplings
                closures.append(equality_coupling(m, e, label, lambda j: self._name("joint", j)))
                continue
            if kind not in (mujoco.mjtEq.mjEQ_CONNECT, mujoco.mjtEq.mjEQ_WELD):
                what = f"equality {label!r}" if m.eq(e).name else f"unnamed equality #{e + 1}"
                tag = mujoco.mjtEq(kind).name.removeprefix("mjEQ_").lower()
                raise MechanismError(f"{self._where}: {what}: <{tag}> is not supported, only <connect>, <weld>, "
                                     "<joint> and <tendon>")
            ids = (int(m.eq_obj1id[e]), int(m.eq_obj2id[e]))
            if m.eq_objtype[e] == mujoco.mjtObj.mjOBJ_SITE:
                bodies = [int(m.site_bodyid[i]) for i in ids]
                local = [_se3(m.site_quat[i], m.site_pos[i]) for i in ids]
            elif kind == mujoco.mjtEq.mjEQ_CONNECT:
                bodies, local = list(ids), [pin.SE3(np.eye(3), data[0:3]), pin.SE3(np.eye(3), data[3:6])]
            else:  # MuJoCo: body1 * (data[3:6], relpose quat data[6:10]) meets body2 * data[0:3]
                bodies, local = list(ids), [_se3(data[6:10], data[3:6]), pin.SE3(np.eye(3), data[0:3])]
            weld = kind == mujoco.mjtEq.mjEQ_WELD and data[10] != 0.0  # torquescale 0: no rotational rows
            names = []
            for side, b, x in zip("ab", bodies, local):
                names.append(_unique(model, f"{label}_{side}"))
                placement = self._here[b] * x
                model.addFrame(pin.Frame(names[-1], int(self._joint_of_body[b]), placement, pin.FrameType.OP_FRAME))
            closures.append((FrameClosure if weld else PointClosure)(*names))
        return closures

    def _skipped_equality(self, e: int) -> bool:
        """Whether equality ``e`` is left out, as MuJoCo leaves it out (a notice in :attr:`notices`): inactive
        (``active="false"``), or between two static bodies (both welded to the world: no dof, so MuJoCo makes no
        row of it). Two moving bodies welded to each other are not skipped: MuJoCo keeps rows whose Jacobian is
        zero only to rounding, and the closure is refused as constraining nothing."""
        m = self.mj
        what = f"equality {m.eq(e).name!r}" if m.eq(e).name else f"unnamed equality #{e + 1}"
        if not m.eq_active0[e]:
            self.notices.append(f"{what} is inactive (active=\"false\"): skipped, as MuJoCo does")
            return True
        kind, objtype = int(m.eq_type[e]), int(m.eq_objtype[e])
        if kind not in (mujoco.mjtEq.mjEQ_CONNECT, mujoco.mjtEq.mjEQ_WELD):
            return False
        ids = (int(m.eq_obj1id[e]), int(m.eq_obj2id[e]))
        bodies = [int(m.site_bodyid[i]) for i in ids] if objtype == mujoco.mjtObj.mjOBJ_SITE else list(ids)
        if int(m.body_weldid[bodies[0]]) or int(m.body_weldid[bodies[1]]):
            return False
        names = " and ".join(repr(self._name("body", b)) for b in bodies)
        self.notices.append(f"{what} between bodies {names} (both welded to the world) constrains nothing: skipped, "
                            "as MuJoCo does")
        return True

    def mechanism(self, **options: Any) -> ClosedLoopMechanism:
        """The :class:`ClosedLoopMechanism` (``options`` as there; ``q_reference`` defaults to the keyframe)."""
        options.setdefault("q_reference", self.q_reference)
        options.setdefault("dampers", self.dampers)
        options.setdefault("tendons", self.tendons)
        mech = ClosedLoopMechanism(self.model, self.closures, self.actuated, self.springs, self.gravity, **options)
        mech.notices = tuple(self.notices)
        return mech


def _nv(m: mujoco.MjModel, j: int) -> int:
    """The number of velocities of joint ``j``."""
    return {int(_JNT.mjJNT_FREE): 6, int(_JNT.mjJNT_BALL): 3}.get(int(m.jnt_type[j]), 1)


def _se3(quat: np.ndarray, pos: np.ndarray) -> pin.SE3:
    """The placement of a MuJoCo (w, x, y, z) quaternion and position."""
    w, x, y, z = (float(c) for c in quat)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix(), np.asarray(pos, dtype=float))


def _unique(model: pin.Model, name: str) -> str:
    """``name``, suffixed until no frame of ``model`` carries it."""
    out, k = name, 1
    while model.existFrame(out):
        out, k = f"{name}_{k}", k + 1
    return out

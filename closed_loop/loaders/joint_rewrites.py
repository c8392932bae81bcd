r"""Joint type rewrites of a URDF tree: Gepetto's ``robot.yaml`` vocabulary (``joint_name`` / ``joint_type``).

URDF has no ball or universal joint, so models that close their loops through such joints write them as
revolutes and say in a side file which joint is really what. The sidecar key ``joint_types`` (a table,
joint name -> type) reads that vocabulary one to one; the tree is rebuilt with each named joint replaced,
at the same joint placement (the URDF joint's origin), the same bodies, inertias and frames:

* ``SPHERICAL``: a ball (Pinocchio ``JointModelSpherical``, quaternion x y z w, angular velocity in the
  joint frame), same name;
* ``UJOINT_AB`` (A, B among X, Y, Z, e.g. ``UJOINT_ZY``): a universal joint, two revolutes about the joint
  frame's axes A then B, named ``NAME_A`` and ``NAME_B`` (the body and every frame of the joint on the second);
* ``FIXED``: no joint, the body welded to its parent at the revolute's zero (what ``pin.buildReducedModel``
  does at the neutral configuration; its JOINT frame becomes a FIXED_JOINT frame).

Types are case-insensitive. A replaced joint keeps none of the revolute's own numbers (damping, armature,
friction, limits: a ball or universal joint has other coordinates), as in Gepetto's loader; every other
joint keeps all of them. Frames keep their names and placements, so the closures of ``robot.yaml``
translate one to one. The MuJoCo rebuild (:mod:`closed_loop.mujoco.builder`) writes the rewritten tree.
"""

from __future__ import annotations

import pinocchio as pin

from closed_loop.errors import MechanismError, nearest_names

_AXES = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}
#: the types accepted (upper case)
TYPES = ("SPHERICAL", "FIXED", *(f"UJOINT_{a}{b}" for a in "XYZ" for b in "XYZ" if a != b))
_PER_VELOCITY = ("armature", "damping", "friction", "lowerEffortLimit", "upperEffortLimit", "lowerVelocityLimit",
                 "upperVelocityLimit", "lowerDryFrictionLimit", "upperDryFrictionLimit")
_PER_POSITION = ("lowerPositionLimit", "upperPositionLimit")


def check(rewrites: object, where: str = "sidecar: 'joint_types'") -> dict[str, str]:
    """``rewrites`` as {joint name: upper-case type}, or a one-line :class:`MechanismError`."""
    if not isinstance(rewrites, dict):
        raise MechanismError(f"{where} must be a table of joint name = type, got {rewrites!r}")
    out = {}
    for name, kind in rewrites.items():
        if not isinstance(kind, str) or kind.upper() not in TYPES:
            raise MechanismError(f"{where}: joint {name!r}: type must be one of SPHERICAL, FIXED, UJOINT_XY ... "
                                 f"(two different axes among X, Y, Z), got {kind!r}")
        out[name] = kind.upper()
    return out


def rewrite(model: pin.Model, rewrites: dict[str, str]) -> pin.Model:
    """The tree ``model`` with the joints of ``rewrites`` ({name: type}, :func:`check`) replaced (module docstring).
    A name that no joint of the tree has is refused in one line with the nearest joint names (Unicode-folded,
    :func:`~closed_loop.errors.nearest_names`): leaving it out, as Gepetto's loader does, would keep a revolute
    where the file asks for another joint, a model other than the one declared (``disney_robot`` names
    ``left_spherical_free_foot``, which its URDF spells ``left_sĥerical_free_foot``)."""
    rewrites, joints = check(rewrites), list(model.names)[1:]
    for name in rewrites:
        if name not in joints:
            raise MechanismError(f"sidecar 'joint_types': unknown joint {name!r}" + nearest_names(name, joints, "joints"))
        if model.joints[model.getJointId(name)].nv != 1:
            raise MechanismError(f"sidecar: 'joint_types': joint {name!r} is not a 1-dof joint")
    new = pin.Model()
    new.name, new.gravity = model.name, model.gravity
    carrier = {0: (0, pin.SE3.Identity())}  # old joint id -> (new joint carrying its body, its frame in that joint's)
    first = {}  # old joint id -> the first new joint (a universal joint's first revolute)
    kept = []  # (old joint id, new joint id) of joints kept as they are
    for jid in range(1, model.njoints):
        name = model.names[jid]
        parent, offset = carrier[model.parents[jid]]
        place = offset * model.jointPlacements[jid]
        kind = rewrites.get(name)
        if kind == "FIXED":  # welded at the revolute's zero: its body on the parent joint
            new.appendBodyToJoint(parent, model.inertias[jid], place)
            carrier[jid] = (parent, place)
            first[jid] = parent
            continue
        jmodel = model.joints[jid]
        if kind == "SPHERICAL":
            jmodel = pin.JointModelSpherical()
        elif kind is not None:  # UJOINT_AB
            a, b = kind[-2], kind[-1]
            parent = new.addJoint(parent, _AXES[a](), place, f"{name}_{a}")
            first[jid] = parent
            jmodel, place, name = _AXES[b](), pin.SE3.Identity(), f"{name}_{b}"
        nid = new.addJoint(parent, jmodel, place, name)
        new.appendBodyToJoint(nid, model.inertias[jid], pin.SE3.Identity())
        carrier[jid] = (nid, pin.SE3.Identity())
        first.setdefault(jid, nid)
        if kind is None:
            kept.append((jid, nid))
    _copy_joint_numbers(model, new, kept)
    _copy_frames(model, new, rewrites, carrier, first)
    return new


def _copy_joint_numbers(old: pin.Model, new: pin.Model, kept: list[tuple[int, int]]) -> None:
    """Armature, damping, friction, effort and velocity limits, position limits of the joints kept."""
    for field in (*_PER_VELOCITY, *_PER_POSITION):
        src, dst = getattr(old, field), getattr(new, field).copy()
        for jid, nid in kept:
            a, b = old.joints[jid], new.joints[nid]
            if field in _PER_VELOCITY:
                dst[b.idx_v : b.idx_v + b.nv] = src[a.idx_v : a.idx_v + a.nv]
            else:
                dst[b.idx_q : b.idx_q + b.nq] = src[a.idx_q : a.idx_q + a.nq]
        setattr(new, field, dst)


def _copy_frames(old: pin.Model, new: pin.Model, rewrites: dict[str, str], carrier: dict, first: dict) -> None:
    """Every frame of ``old`` (but the universe), same name, type and placement, on the joint that now carries
    it; a universal joint's JOINT frame becomes the JOINT frames of its two revolutes; a fixed joint's JOINT frame
    becomes a FIXED_JOINT frame on its parent."""
    index = {}  # old frame id -> new frame id
    for fid in range(1, len(old.frames)):
        f = old.frames[fid]
        parent_frame = index.get(int(f.parentFrame), 0)
        joint = int(f.parentJoint)
        kind = rewrites.get(old.names[joint]) if joint else None
        nid, offset = carrier[joint]
        if f.type == pin.FrameType.JOINT and kind is not None and kind.startswith("UJOINT_"):
            base = old.names[joint]
            a = new.addFrame(pin.Frame(f"{base}_{kind[-2]}", first[joint], parent_frame, pin.SE3.Identity(),
                                       pin.FrameType.JOINT), False)
            index[fid] = new.addFrame(pin.Frame(f"{base}_{kind[-1]}", nid, a, pin.SE3.Identity(),
                                                pin.FrameType.JOINT), False)
            continue
        ftype = pin.FrameType.FIXED_JOINT if kind == "FIXED" and f.type == pin.FrameType.JOINT else f.type
        frame = pin.Frame(f.name, nid, parent_frame, offset * pin.SE3(f.placement), ftype)
        index[fid] = new.addFrame(frame, False)


def rewritten_names(rewrites: dict[str, str]) -> dict[str, list[str]]:
    """{old joint name: the names of the joints that replace it} (none for FIXED)."""
    out = {}
    for name, kind in check(rewrites).items():
        out[name] = [] if kind == "FIXED" else [f"{name}_{kind[-2]}", f"{name}_{kind[-1]}"] if kind != "SPHERICAL" \
            else [name]
    return out


__all__ = ["TYPES", "check", "rewrite", "rewritten_names"]

"""Load a closed-loop mechanism from a cut-open URDF tree and a TOML sidecar.

URDF cannot express loops, so the tree comes from the URDF (a ``floating`` joint becomes a
Pinocchio free flyer; every number and the tree structure are checked first, :mod:`.urdf_check`)
and the rest from a sidecar file::

    actuated_joints = ["active_1", "active_2"]     # required
    gravity_m_per_s2 = [0.0, 0.0, -9.81]           # optional (default: Pinocchio's)

    [[closures]]                                   # any number
    type = "point"                                 # "point" (3D ball), "frame" (6D weld) or "masked"
    frame_a = "link_a_tip"                         # frame (URDF link) names of the tree
    frame_b = "link_b_tip"
    # mask = [true, true, true, true, true, false] # "masked" only: linear x y z, angular x y z (frame_a axes)
    # tolerance_m = 1e-12                          # optional assembly tolerances of this closure: at most
    # tolerance_rad = 1e-12                        # 1e-3 of the mechanism's size (m; the diagonal of the box
                                                   # around its frames at the neutral configuration) and 1e-3 rad

    [[closures]]                                   # a coupling (a gear): joint - joint_ref = p(leader - leader_ref)
    type = "coupling"
    joint = "follower"                             # or a length: {joint_1 = 0.5, joint_2 = 0.5}
    leader = "motor"                               # optional (without it the joint is held at joint_ref + c0)
    polycoef = [0.0, 3.0]                          # c0..c4 of p(x) = c0 + c1 x + ... + c4 x^4 (default [0, 1])
    # joint_ref = 0.0                              # optional references (m or rad, default 0)
    # leader_ref = 0.0
    # tolerance = 1e-12                            # optional, in the follower's unit: at most 1e-3 rad (hinge) or
                                                   # 1e-3 of the mechanism's size (slide), times the coefficient

    [[springs]]                                    # any number, on 1-dof joints
    joint = "passive_1"
    stiffness = 10000.0                            # N/m (prismatic) or N m/rad (revolute)
    rest = 0.0                                     # m or rad (optional, default 0)

    [[dampers]]                                    # any number (URDF <dynamics damping> is read too)
    joint = "passive_1"
    damping = 2.0                                  # N s/m (prismatic) or N m s/rad (revolute)

    [[tendons]]                                    # fixed tendons (closed_loop.tendons), any number
    name = "split"
    joints = {left = 0.5, right = 0.5}            # length L = sum coef q (1-dof joints)
    stiffness = 0.0                                # N/m or N m/rad of L (optional, default 0)
    damping = 0.0                                  # N s/m or N m s/rad of L (optional, default 0)
    springlength = 0.0                             # rest length, m or rad (optional, default 0)

    [joint_types]                                  # optional: Gepetto's robot.yaml joint_name / joint_type (an
                                                   # unknown name is refused, with the nearest joint names)
    spherical_free_hip = "SPHERICAL"               # a ball at the revolute's origin
    free_knee = "UJOINT_YZ"                        # two revolutes about the joint frame's y then z: free_knee_Y, free_knee_Z
    toe_rev = "FIXED"                              # welded at zero (closed_loop.loaders.joint_rewrites)

A URDF ``<mimic joint="x" multiplier="m" offset="o"/>`` is read as the coupling ``q = m q_x + o``
(:mod:`.mimic`), never dropped. ``actuated_joints`` may be empty (a passive mechanism); a coupling follower
listed beside its actuated leader is left out of them with a notice (:func:`closed_loop.declaration.coupled_motors`). An optional
``independent_joints = ["rod_spin"]`` names unactuated joints to take as the independent
coordinates where the closures leave a choice (free spins, floating bases, sprung joints). Unknown keys are rejected, so
that a typo cannot silently drop a closure. The reference configuration is the neutral
one, assembled.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from closed_loop.closures import CLOSURE_TYPES, MaskedClosure
from closed_loop.couplings import Coupling, sidecar_coupling, velocity_of
from closed_loop.tendons import sidecar_tendon
from closed_loop.errors import MechanismError, shown
from closed_loop.mechanism import ClosedLoopMechanism
from closed_loop.loaders.files import regular_file
from closed_loop.loaders.mimic import mimic_couplings
from closed_loop.springs import JointDamper, JointSpring, number
from closed_loop.loaders.urdf_check import check_urdf

_TOP_KEYS = {"actuated_joints", "independent_joints", "gravity_m_per_s2", "closures", "springs", "dampers",
             "joint_types", "tendons"}
_CLOSURE_KEYS = {"type", "frame_a", "frame_b", "mask", "tolerance_m", "tolerance_rad"}
_SPRING_KEYS = {"joint", "stiffness", "rest"}
_DAMPER_KEYS = {"joint", "damping"}


def load(urdf: str | Path, sidecar: str | Path | dict[str, Any], **options: Any) -> ClosedLoopMechanism:
    """The mechanism described by ``urdf`` and ``sidecar``.

    ``urdf`` is URDF text (starting with ``<``) or a path; ``sidecar`` is TOML
    text (containing ``=``), a path, or the already parsed dictionary. Extra
    keyword ``options`` go to :class:`~closed_loop.mechanism.ClosedLoopMechanism`.
    The URDF's ``<mimic>`` joints are couplings (:mod:`.mimic`), after the sidecar's closures.
    """
    text = _text(urdf, "URDF", lambda s: s.lstrip().startswith("<"))
    model = build_tree(text)
    spec = read_sidecar(sidecar)
    return from_spec(model, spec, extra_closures=mimic_couplings(text), **options)


def build_tree(urdf: str | Path) -> pin.Model:
    """Pinocchio model of the URDF tree (text or path), its numbers and structure checked first (:mod:`.urdf_check`)."""
    text = _text(urdf, "URDF", lambda s: s.lstrip().startswith("<"))
    check_urdf(text)
    try:
        return pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        raise MechanismError(f"cannot build a Pinocchio model from the URDF: {exc}") from None


def read_sidecar(sidecar: str | Path | dict[str, Any]) -> dict[str, Any]:
    """The sidecar as a dictionary (TOML text, path or dictionary)."""
    if isinstance(sidecar, dict):
        return sidecar
    text = _text(sidecar, "sidecar", lambda s: "=" in s)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MechanismError(f"sidecar is not valid TOML: {exc}") from None


def from_spec(model: pin.Model, spec: dict[str, Any], extra_closures=(), **options: Any) -> ClosedLoopMechanism:
    """The mechanism of tree ``model`` declared by the sidecar dictionary ``spec`` (and ``extra_closures``)."""
    _check_keys(spec, _TOP_KEYS, "sidecar")
    if "joint_types" in spec:  # Gepetto's robot.yaml joint_name / joint_type (closed_loop.loaders.joint_rewrites)
        from closed_loop.loaders.joint_rewrites import rewrite

        model = rewrite(model, spec["joint_types"])
    if "actuated_joints" not in spec:
        raise MechanismError("sidecar: missing 'actuated_joints'")
    actuated = spec["actuated_joints"]
    if not isinstance(actuated, list) or not all(isinstance(j, str) for j in actuated):
        raise MechanismError(f"sidecar: 'actuated_joints' must be a list of joint names, got {shown(actuated)}")
    closures = [_closure(c, f"sidecar closures[{i}]") for i, c in enumerate(_tables(spec, "closures"))]
    _bound_tolerances(model, closures)
    springs = []
    for i, s in enumerate(_tables(spec, "springs")):
        _check_keys(s, _SPRING_KEYS, f"sidecar springs[{i}]", required={"joint", "stiffness"})
        springs.append(JointSpring(s["joint"], s["stiffness"], s.get("rest", 0.0)))
    dampers = []
    for i, d in enumerate(_tables(spec, "dampers")):
        _check_keys(d, _DAMPER_KEYS, f"sidecar dampers[{i}]", required=_DAMPER_KEYS)
        dampers.append(JointDamper(d["joint"], d["damping"]))
    gravity = spec.get("gravity_m_per_s2")
    if gravity is not None:
        if not isinstance(gravity, list):
            raise MechanismError(f"sidecar: 'gravity_m_per_s2' must be 3 numbers, got {shown(gravity)}")
        gravity = np.array([number(g, "sidecar: 'gravity_m_per_s2'") for g in gravity])
    options.setdefault("dampers", dampers)
    options.setdefault("tendons", [sidecar_tendon(t, f"sidecar tendons[{i}]") for i, t in enumerate(_tables(spec, "tendons"))])
    independent = spec.get("independent_joints", [])
    if not isinstance(independent, list) or not all(isinstance(j, str) for j in independent):
        raise MechanismError(f"sidecar: 'independent_joints' must be a list of joint names, got {shown(independent)}")
    options.setdefault("independent_joints", independent)
    return ClosedLoopMechanism(model, [*closures, *extra_closures], actuated, springs, gravity, **options)


def _closure(c: dict[str, Any], where: str):
    """One closure of the sidecar."""
    if c.get("type") == "coupling":
        return sidecar_coupling(c, where)
    _check_keys(c, _CLOSURE_KEYS, where, required={"type", "frame_a", "frame_b"})
    kind = c["type"]
    if kind not in CLOSURE_TYPES:
        raise MechanismError(f"{where}: type must be one of {', '.join(CLOSURE_TYPES)}, got {kind!r}")
    tolerances = {}
    for key, name in (("tolerance_m", "tolerance"), ("tolerance_rad", "angular_tolerance")):
        if key in c:
            tolerances[name] = number(c[key], f"{where}: '{key}'")
    if kind == "masked":
        if "mask" not in c:
            raise MechanismError(f"{where}: missing key 'mask'")
        mask = c["mask"]
        if not isinstance(mask, list) or not all(isinstance(x, bool) for x in mask):
            raise MechanismError(f"{where}: mask must be 6 booleans, got {shown(mask)}")
        return MaskedClosure(c["frame_a"], c["frame_b"], mask, **tolerances)
    if "mask" in c:
        raise MechanismError(f"{where}: 'mask' belongs to type \"masked\" only")
    return CLOSURE_TYPES[kind](c["frame_a"], c["frame_b"], **tolerances)


#: the largest closure tolerance a sidecar may set: this fraction of the mechanism's size (m per m), and in rad
TOLERANCE_MAX_RELATIVE = 1e-3
TOLERANCE_MAX_RAD = 1e-3
#: the smallest size a mechanism is taken to have, m (so that a model drawn at one point still gets a bound)
SIZE_MIN_M = 1e-3


def characteristic_length(model: pin.Model) -> float:
    """The mechanism's size, m: the diagonal of the box around every frame's origin at the neutral configuration
    (at least :data:`SIZE_MIN_M`)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    points = np.array([f.translation for f in data.oMf])
    return max(float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))), SIZE_MIN_M)


def coupling_tolerance_max(model: pin.Model, coupling: Coupling, size: float) -> tuple[float, str]:
    r"""(the largest tolerance of ``coupling``'s row, its unit): a joint :math:`q_i` of the follower length
    :math:`L_b = \sum_i c_i q_i` may then miss its value by at most the point and frame closures' bounds,
    :data:`TOLERANCE_MAX_RAD` for a hinge, :data:`TOLERANCE_MAX_RELATIVE` of the mechanism's ``size`` (m) for a
    slide: :math:`\min_i |c_i|\,\text{bound}_i`, in the follower's unit (rad, m, or "(m and rad)" for a length of both)."""
    bounds, units = [], set()
    for joint, c in coupling.follower:
        velocity_of(model, joint, f"coupling {coupling.name!r}")  # a hinge or a slide, or a one-line refusal
        slide = model.joints[model.getJointId(joint)].shortname().startswith("JointModelP")  # PX, PY, PZ, unaligned
        units.add("m" if slide else "rad")
        bounds.append(abs(c) * (TOLERANCE_MAX_RELATIVE * size if slide else TOLERANCE_MAX_RAD))
    return min(bounds), units.pop() if len(units) == 1 else "(m and rad)"


def _bound_tolerances(model: pin.Model, closures) -> None:
    """Refuse a sidecar closure tolerance above :data:`TOLERANCE_MAX_RELATIVE` of the mechanism's size (m) or
    :data:`TOLERANCE_MAX_RAD` (rad), a coupling's above the same bounds on its follower's joints
    (:func:`coupling_tolerance_max`): a loop "closed" that loosely gives forces off by as much."""
    size = None
    geometric = tuple(CLOSURE_TYPES.values())  # point, frame, masked
    for i, c in enumerate(closures):
        if isinstance(c, Coupling) and c.tolerance is not None:
            size = characteristic_length(model) if size is None else size
            bound, unit = coupling_tolerance_max(model, c, size)
            if c.tolerance > bound:
                follower = " + ".join(j if k == 1.0 else f"{k:g} {j}" for j, k in c.follower)
                raise MechanismError(
                    f"sidecar closures[{i}]: coupling 'tolerance' = {c.tolerance:g} {unit} is above {bound:.3g} {unit}, "
                    f"the bound of its follower {follower!r} ({TOLERANCE_MAX_RAD:g} rad for a hinge, "
                    f"{TOLERANCE_MAX_RELATIVE:g} of the mechanism's size, {size:.3g} m, for a slide; times the "
                    "joint's coefficient)")
        if not isinstance(c, geometric):
            continue
        if c.tolerance is not None:
            size = characteristic_length(model) if size is None else size
            if c.tolerance > TOLERANCE_MAX_RELATIVE * size:
                raise MechanismError(
                    f"sidecar closures[{i}]: 'tolerance_m' = {c.tolerance:g} m is above {TOLERANCE_MAX_RELATIVE:g} "
                    f"of the mechanism's size ({size:.3g} m, the diagonal of the box around its frames at the neutral "
                    f"configuration): at most {TOLERANCE_MAX_RELATIVE * size:.3g} m")
        if c.angular_tolerance is not None and c.angular_tolerance > TOLERANCE_MAX_RAD:
            raise MechanismError(f"sidecar closures[{i}]: 'tolerance_rad' = {c.angular_tolerance:g} rad is above "
                                 f"{TOLERANCE_MAX_RAD:g} rad")


def _text(source: str | Path, what: str, is_text) -> str:
    if isinstance(source, str) and is_text(source):
        return source
    path = regular_file(source, f"{what} file")  # checked before it is opened: a FIFO would block the read
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MechanismError(f"cannot read {what} file '{path}': {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise MechanismError(f"{what} file '{path}' is not UTF-8 text (byte {exc.start}): is it binary?") from None


def _tables(spec: dict[str, Any], key: str) -> list[dict[str, Any]]:
    tables = spec.get(key, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise MechanismError(f"sidecar: '{key}' must be an array of tables ([[{key}]])")
    return tables


def _check_keys(table: dict[str, Any], known: set[str], where: str, required: set[str] = frozenset()) -> None:
    unknown = sorted(set(table) - known)
    if unknown:
        raise MechanismError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(known))})")
    missing = sorted(required - set(table))
    if missing:
        raise MechanismError(f"{where}: missing key '{missing[0]}'")


def load_path(model: str | Path, loops: str | Path | None = None, **options: Any) -> ClosedLoopMechanism:
    """The mechanism of a model file: ``NAME.urdf`` with its sidecar (``loops``, default ``NAME.loops.toml``
    beside it) or an MJCF ``NAME.xml`` (:mod:`.mjcf`; ``loops`` must then be None)."""
    path = Path(model)
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        sidecar = path.with_suffix(".loops.toml") if loops is None else Path(loops)
        if not (sidecar.exists() or sidecar.is_symlink()):  # one that is not a regular file: said by _text
            raise MechanismError(f"no loop sidecar '{sidecar}' for '{path}' (give one with --loops)")
        return load(path, sidecar, **options)
    if suffix == ".xml":
        if loops is not None:
            raise MechanismError(f"'{path}' is MJCF: its closures are its <equality> elements, --loops does not apply")
        from closed_loop.loaders.mjcf import load_mjcf

        return load_mjcf(path, **options)
    raise MechanismError(f"'{path}': a model is a .urdf (with a .loops.toml sidecar) or an MJCF .xml file")

r"""Every number of a URDF parsed and physically valid, or a one-line refusal, before Pinocchio reads it.

Pinocchio's URDF parser logs an unparsable number (``ixx="np.float64(0.001)"``) and goes on with zero,
accepts ``nan``, ``inf`` and negative masses, and crashes on a joint cycle; so the XML is read here
first. Checked, each failure naming the element, the attribute and its text:

* every numeric attribute (``origin xyz rpy``, ``axis xyz``, ``limit lower upper effort velocity``,
  ``mass value``, ``inertia ixx .. izz``, ``dynamics damping friction``, ``mimic``, ``calibration``,
  ``safety_controller``, geometry sizes, colours) is the right count of finite numbers;
* a mass is >= 0 kg; an ``<inertial>`` gives both its ``<mass>`` and its six ``<inertia>`` values (no
  zero inertia the file did not say); the inertia tensor (kg m^2) is positive semi-definite and its
  principal moments satisfy the triangle inequality :math:`I_1 + I_2 \ge I_3` (relative tolerance
  :data:`INERTIA_RTOL`); damping and friction are >= 0;
* the axis of a joint that moves along or about it is not zero (a ``fixed`` or ``floating`` joint's
  ``<axis>`` is ignored, as the URDF format says); every joint names an existing parent and child
  link; no link is the child of two joints and the joints form no cycle (the tree is walked without
  recursion, so any depth loads).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from closed_loop.errors import MechanismError

#: Relative tolerance (of the trace) of the positive semi-definiteness and triangle-inequality checks.
INERTIA_RTOL = 1e-9

#: Joint types whose ``<axis>`` the URDF format ignores (exporters such as onshape-to-robot write
#: ``<axis xyz="0 0 0"/>`` on them).
_AXISLESS = frozenset({"fixed", "floating"})

#: tag -> {attribute: number of values}
NUMBERS: dict[str, dict[str, int]] = {
    "origin": {"xyz": 3, "rpy": 3},
    "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "dynamics": {"damping": 1, "friction": 1},
    "mimic": {"multiplier": 1, "offset": 1},
    "calibration": {"rising": 1, "falling": 1, "reference_position": 1},
    "safety_controller": {"soft_lower_limit": 1, "soft_upper_limit": 1, "k_position": 1, "k_velocity": 1},
    "box": {"size": 3},
    "cylinder": {"radius": 1, "length": 1},
    "sphere": {"radius": 1},
    "mesh": {"scale": 3},
    "color": {"rgba": 4},
}
_NON_NEGATIVE = {("mass", "value"), ("dynamics", "damping"), ("dynamics", "friction")}


def check_urdf(text: str) -> None:
    """Refuse (one-line :class:`MechanismError`) a URDF text with a bad number or a non-tree structure."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise MechanismError(f"cannot build a Pinocchio model from the URDF: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise MechanismError(f"the URDF's root element is <{root.tag}>, not <robot>")
    links = {}
    for link in root.iter("link"):
        name = link.get("name")
        if name is None:
            raise MechanismError("URDF <link> without a 'name'")
        links[name] = link
    for owner in (*root.findall("link"), *root.findall("joint")):
        where = f"URDF <{owner.tag} {owner.get('name')!r}>"
        for el in owner.iter():
            for key, n in NUMBERS.get(el.tag, {}).items():
                text_value = el.get(key)
                if text_value is not None:
                    values = _numbers(text_value, n, f"{where} <{el.tag} {key}>")
                    if (el.tag, key) in _NON_NEGATIVE and values[0] < 0.0:
                        raise MechanismError(f"{where} <{el.tag} {key}>: must be >= 0, got {text_value!r}")
        if owner.tag == "link":
            for inertial in owner.findall("inertial"):
                _inertial(inertial, where)
        else:
            axis = owner.find("axis")
            moves_on_axis = owner.get("type") not in _AXISLESS
            if moves_on_axis and axis is not None and axis.get("xyz") is not None and not np.any(_numbers(axis.get("xyz"), 3, "")):
                raise MechanismError(f"{where} <axis xyz>: a joint axis cannot be zero, got {axis.get('xyz')!r}")
    _tree(root, links)


def _numbers(text: str, n: int, where: str) -> np.ndarray:
    parts = text.split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = None
    if values is None or len(values) != n or not all(math.isfinite(v) for v in values):
        what = "a finite number" if n == 1 else f"{n} finite numbers"
        raise MechanismError(f"{where}: must be {what}, got {text!r}")
    return np.array(values)


def _inertial(inertial: ET.Element, where: str) -> None:
    mass, inertia = inertial.find("mass"), inertial.find("inertia")
    if mass is None or mass.get("value") is None:
        raise MechanismError(f"{where} <inertial>: no <mass value> (an <inertial> must give its mass, kg)")
    if inertia is None or any(inertia.get(k) is None for k in NUMBERS["inertia"]):
        missing = "<inertia>" if inertia is None else next(k for k in NUMBERS["inertia"] if inertia.get(k) is None)
        raise MechanismError(f"{where} <inertial>: missing {missing} (an <inertial> must give all six moments, kg m^2)")
    v = {k: float(inertia.get(k)) for k in NUMBERS["inertia"]}
    tensor = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    moments = np.linalg.eigvalsh(tensor)
    tol = INERTIA_RTOL * max(float(np.abs(moments).sum()), 1e-300)
    text = " ".join(f"{k}={inertia.get(k)}" for k in NUMBERS["inertia"])
    if moments[0] < -tol:
        raise MechanismError(f"{where} <inertia {text}>: not positive semi-definite (principal moments "
                             f"{moments.tolist()} kg m^2)")
    if moments[0] + moments[1] < moments[2] - tol:
        raise MechanismError(f"{where} <inertia {text}>: principal moments {moments.tolist()} kg m^2 break the "
                             "triangle inequality I1 + I2 >= I3")


def _tree(root: ET.Element, links: dict[str, ET.Element]) -> None:
    parent_of: dict[str, tuple[str, str]] = {}  # child link -> (parent link, joint)
    for joint in root.iter("joint"):
        if joint.find("parent") is None and joint.find("child") is None:
            continue  # e.g. a <joint> inside <transmission>
        name = joint.get("name")
        ends = []
        for tag in ("parent", "child"):
            el = joint.find(tag)
            link = None if el is None else el.get("link")
            if link not in links:
                raise MechanismError(f"URDF <joint {name!r}>: <{tag} link={link!r}> names no link of the file")
            ends.append(link)
        parent, child = ends
        if child in parent_of:
            raise MechanismError(f"URDF link {child!r} is the child of two joints ({parent_of[child][1]!r}, {name!r}): "
                                 "a URDF is a tree; cut the loop open and close it in the sidecar")
        parent_of[child] = (parent, name)
    rooted: set[str] = set()  # links known to lead up to a root
    for start in parent_of:  # walk up from each link until a root: a cycle returns to a link of the walk
        path, link = [start], start
        while link in parent_of and link not in rooted:
            link, joint = parent_of[link]
            if link in path:
                raise MechanismError(f"URDF joints form a cycle through joint {joint!r} (link {link!r}): "
                                     "a URDF is a tree; cut the loop open and close it in the sidecar")
            path.append(link)
        rooted.update(path)

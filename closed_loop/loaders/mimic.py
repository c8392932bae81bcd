r"""URDF ``<mimic>`` joints read as couplings, never dropped.

A URDF joint ``y`` with ``<mimic joint="x" multiplier="m" offset="o"/>`` moves as :math:`q_y = m\,q_x + o`
(m default 1, o default 0 rad or m). Pinocchio 4.1's ``buildModelFromXML`` ignores the element by default
(``mimic=False``), which would leave ``y`` an independent coordinate; here every ``<mimic>`` becomes the
:class:`~closed_loop.couplings.Coupling` ``y = p(x)`` with ``polycoef = (o, m)`` and references 0, a closure
row like any other. Both joints must be 1-dof with one coordinate (revolute, prismatic; a continuous
joint, two coordinates in Pinocchio, is refused in one line by the coupling). Gazebo's ``<mimicJoint>``
plugin elements are not URDF joints and are not read.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from closed_loop.couplings import Coupling, mimic_coupling
from closed_loop.errors import MechanismError


def mimic_couplings(text: str) -> list[Coupling]:
    """The couplings of every ``<joint><mimic>`` of URDF ``text`` (already checked by :mod:`.urdf_check`)."""
    root = ET.fromstring(text)
    joints = {j.get("name") for j in root.iter("joint")}
    out = []
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        name, leader = joint.get("name"), mimic.get("joint")
        if leader not in joints:
            raise MechanismError(f"URDF joint {name!r}: <mimic joint={leader!r}> names no joint of the file")
        if leader == name:
            raise MechanismError(f"URDF joint {name!r}: <mimic> names the joint itself")
        out.append(mimic_coupling(name, leader, float(mimic.get("multiplier", "1")), float(mimic.get("offset", "0"))))
    return out

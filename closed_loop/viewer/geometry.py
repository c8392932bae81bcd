r"""The visual geometry of a mechanism's model file, as pieces attached to the joints of its Pinocchio tree.

Each :class:`Piece` moves with one joint ``j`` of ``mech.physics.model``: its world placement is
:math:`{}^0M_j\,{}^jM_{piece}` (``data.oMi[j]`` times :attr:`Piece.placement`). Sources:

* URDF (:func:`urdf_pieces`): every ``<visual>`` of a link (``box size``, ``cylinder radius length``
  (axis z), ``sphere radius``, ``mesh filename scale``), placed by its ``<origin>`` in the link frame,
  which is the BODY frame of the same name in Pinocchio; colour from ``<material><color rgba>`` (also a
  material named at the robot level). Mesh files (STL, OBJ, DAE; ``package://P/x`` and ``file://`` names
  included) are looked up relative to the URDF's folder and its parents, and read with coal's mesh loader
  (assimp). A mesh that cannot be found or read is drawn as its link's inertia box (below), with one notice.
* MJCF (:func:`mjcf_pieces`): MuJoCo compiles the file and every geom of the visible groups 0-2 (all groups
  when none is there) is read from the compiled model (``geom_type``, ``geom_size``, pose in its body's frame,
  ``geom_rgba`` or its material's colour): plane, height field and mesh as triangles (``hfield_data``,
  ``mesh_vert``/``mesh_face``, already in the geom's frame), sphere, capsule (a cylinder and two spheres),
  ellipsoid, cylinder and box; an SDF geom has no drawable shape and is left out (noticed). The MuJoCo body
  is the BODY frame of the same name in Pinocchio (:mod:`closed_loop.loaders.mjcf`; an unnamed body ``b`` is
  ``body_b``, :func:`closed_loop.mujoco.coordinates.body_name`). When MuJoCo cannot compile the file as it is
  (a mesh file is missing), the loader's compile (:func:`closed_loop.loaders.mjcf_compile.compile_mjcf`, without the mesh
  geoms of bodies whose inertia is explicit) is drawn, and every body that lost mesh geoms is drawn as its
  inertia box (below), with one notice.
* No visual geometry at all (:func:`inertia_pieces`): every joint's inertia drawn as its *inertia box*, the
  homogeneous box of the same mass and principal moments, :math:`a_x = \sqrt{6 (I_y + I_z - I_x) / m}` (and
  cyclically), at the centre of mass in the principal axes (``numpy.linalg.eigh``).
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from closed_loop.viewer.mjcf_geometry import mjcf_pieces
from closed_loop.viewer.pieces import DEFAULT_RGBA, INERTIA_RGBA, Piece, frame_in_joint, homogeneous, inertia_box
from closed_loop.viewer.pieces import inertia_pieces

__all__ = ["DEFAULT_RGBA", "INERTIA_RGBA", "Piece", "find_mesh", "inertia_box", "inertia_pieces", "load_mesh",
           "mjcf_pieces", "model_pieces", "urdf_pieces"]


def _floats(text: str | None, n: int, default: tuple[float, ...]) -> tuple[float, ...]:
    if text is None:
        return default
    values = tuple(float(x) for x in text.split())
    return values if len(values) == n else default


def _origin(el: ET.Element | None) -> np.ndarray:
    if el is None:
        return np.eye(4)
    xyz = _floats(el.get("xyz"), 3, (0.0, 0.0, 0.0))
    r, p, y = _floats(el.get("rpy"), 3, (0.0, 0.0, 0.0))
    return homogeneous(pin.rpy.rpyToMatrix(r, p, y), np.array(xyz))


def find_mesh(filename: str, folder: Path) -> Path | None:
    """The file a URDF mesh ``filename`` names, relative to ``folder`` (the URDF's) and its parents."""
    if filename.startswith("file://"):
        path = Path(filename[len("file://") :])
        return path if path.is_file() else None
    rest = filename
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        candidates = [rest, f"{package}/{rest}"]
    else:
        candidates = [rest]
    for base in (folder, *list(folder.parents)[:3]):
        for c in candidates:
            if (base / c).is_file():
                return base / c
    return None


def load_mesh(path: Path, scale: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) m, triangles (k, 3)) of a mesh file, by coal's loader (STL, OBJ, DAE, ...)."""
    import coal

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bvh = coal.MeshLoader().load(str(path), np.asarray(scale, dtype=float))
        vertices = np.array(bvh.vertices(), dtype=float).reshape(-1, 3)
        faces = np.array([[t[0], t[1], t[2]] for t in (bvh.tri_indices(i) for i in range(bvh.num_tris))], dtype=np.int64)
    if not len(faces):
        raise ValueError("no triangles")
    return vertices, faces.reshape(-1, 3)


def urdf_pieces(mech, path: Path) -> tuple[list[Piece], list[str]]:
    """The ``<visual>`` pieces of a URDF file (module docstring) and the notices (missing meshes)."""
    root = ET.parse(path).getroot()
    materials = {m.get("name"): m for m in root.findall("material")}
    pieces, missing, bad = [], [], []
    for link in root.findall("link"):
        name = link.get("name", "")
        where = frame_in_joint(mech.physics.model, name)
        if where is None:
            continue
        joint, link_in_joint = where
        for k, visual in enumerate(link.findall("visual")):
            try:
                pieces += _urdf_visual(visual, f"{name}/{k}", joint, link_in_joint, link, materials, path, missing)
            except ValueError as exc:  # a number that is not one: the visual is left out
                bad.append(f"link {name!r} visual {k}: {exc}")
    notices = [f"left out {len(bad)} unreadable visual(s): {'; '.join(bad[:3])}"] if bad else []
    if missing:
        shown = ", ".join(sorted(set(missing))[:3]) + (", ..." if len(set(missing)) > 3 else "")
        notices.append(f"{len(missing)} mesh file(s) not found or unreadable ({shown}): drawn as their links' "
                       "inertia boxes")
    return pieces, notices


def _urdf_visual(visual: ET.Element, label: str, joint: int, link_in_joint: np.ndarray, link: ET.Element,
                 materials: dict, path: Path, missing: list[str]) -> list[Piece]:
    """The piece of one URDF ``<visual>`` (none for an empty one); a missing mesh is added to ``missing``."""
    pieces: list[Piece] = []
    placement = link_in_joint @ _origin(visual.find("origin"))
    material = visual.find("material")
    if material is not None and material.find("color") is None:
        material = materials.get(material.get("name"), material)
    color = None if material is None else material.find("color")
    rgba = _floats(None if color is None else color.get("rgba"), 4, DEFAULT_RGBA)
    geometry = visual.find("geometry")
    shape = None if geometry is None or not len(geometry) else geometry[0]
    if shape is None:
        return pieces
    if shape.tag == "box":
        pieces.append(Piece(label, joint, placement, "box", _floats(shape.get("size"), 3, (0.0,) * 3), rgba=rgba))
    elif shape.tag == "sphere":
        pieces.append(Piece(label, joint, placement, "sphere", (float(shape.get("radius", 0)),), rgba=rgba))
    elif shape.tag == "cylinder":
        size = (float(shape.get("radius", 0)), float(shape.get("length", 0)))
        pieces.append(Piece(label, joint, placement, "cylinder", size, rgba=rgba))
    elif shape.tag == "mesh":
        file = find_mesh(shape.get("filename", ""), path.parent)
        try:
            if file is None:
                raise FileNotFoundError
            vertices, faces = load_mesh(file, _floats(shape.get("scale"), 3, (1.0, 1.0, 1.0)))
        except Exception:  # missing, unreadable or empty: the link's inertia box instead
            missing.append(shape.get("filename", ""))
            box = _link_inertia_box(link, label, joint, link_in_joint)
            return [box] if box is not None else []
        pieces.append(Piece(label, joint, placement, "mesh", vertices=vertices, faces=faces, rgba=rgba))
    return pieces


def _link_inertia_box(link: ET.Element, label: str, joint: int, link_in_joint: np.ndarray) -> Piece | None:
    inertial = link.find("inertial")
    if inertial is None or inertial.find("mass") is None:
        return None
    i = inertial.find("inertia")
    get = (lambda k: float(i.get(k, 0.0))) if i is not None else (lambda k: 0.0)
    I = np.array([[get("ixx"), get("ixy"), get("ixz")], [get("ixy"), get("iyy"), get("iyz")],
                  [get("ixz"), get("iyz"), get("izz")]])
    frame = link_in_joint @ _origin(inertial.find("origin"))
    R, c = frame[:3, :3], frame[:3, 3]
    return inertia_box(label, joint, pin.Inertia(float(inertial.find("mass").get("value", 0)), c, R @ I @ R.T))


def model_pieces(mech, path: str | Path) -> tuple[list[Piece], list[str]]:
    """The pieces of model file ``path`` (a ``.urdf`` or an MJCF ``.xml``) and the notices; the inertia boxes
    of the joints when the file has no visual geometry."""
    path = Path(path)
    pieces, notices = (urdf_pieces if path.suffix.lower() == ".urdf" else mjcf_pieces)(mech, path)
    if not pieces:
        pieces = inertia_pieces(mech)
        notices.append("the model has no visual geometry: every body is drawn as its inertia box (same mass and "
                       "principal moments)")
    return pieces, notices

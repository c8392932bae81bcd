r"""The geoms of an MJCF file as :class:`~closed_loop.viewer.pieces.Piece` s (:mod:`closed_loop.viewer.geometry`
describes what is drawn, and how a file MuJoCo cannot compile as it is, e.g. with missing mesh files, is drawn)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from closed_loop.viewer.pieces import Piece, frame_in_joint, homogeneous, inertia_box


def mjcf_pieces(mech, path: Path) -> tuple[list[Piece], list[str]]:
    """The geoms of an MJCF file (module docstring) and the notices."""
    import mujoco

    from closed_loop.mujoco.coordinates import body_name

    m, stripped, notices = _compile_for_geoms(path)
    if m is None:
        return [], notices
    T = mujoco.mjtGeom
    groups = [g for g in range(m.ngeom) if m.geom_group[g] <= 2] or list(range(m.ngeom))
    pieces, skipped = _stripped_mesh_boxes(mech, m, stripped), []
    for g in groups:
        body = body_name(m, int(m.geom_bodyid[g]))
        where = (0, np.eye(4)) if m.geom_bodyid[g] == 0 else frame_in_joint(mech.physics.model, body)
        if where is None:
            skipped.append(f"geom {g} of unknown body {body!r}")
            continue
        joint, body_in_joint = where
        quat = m.geom_quat[g]  # w x y z
        R = pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).toRotationMatrix()
        placement = body_in_joint @ homogeneous(R, m.geom_pos[g])
        rgba = tuple(float(x) for x in (m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]))
        kind, size = int(m.geom_type[g]), np.array(m.geom_size[g], dtype=float).tolist()
        label = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"{body}/geom{g}"
        if kind == T.mjGEOM_SPHERE:
            pieces.append(Piece(label, joint, placement, "sphere", (size[0],), rgba=rgba))
        elif kind == T.mjGEOM_ELLIPSOID:
            pieces.append(Piece(label, joint, placement, "ellipsoid", tuple(size), rgba=rgba))
        elif kind == T.mjGEOM_BOX:
            pieces.append(Piece(label, joint, placement, "box", tuple(2.0 * x for x in size), rgba=rgba))
        elif kind in (T.mjGEOM_CYLINDER, T.mjGEOM_CAPSULE):
            pieces.append(Piece(label, joint, placement, "cylinder", (size[0], 2.0 * size[1]), rgba=rgba))
            if kind == T.mjGEOM_CAPSULE:
                for s in (-1.0, 1.0):
                    end = placement @ homogeneous(np.eye(3), np.array([0.0, 0.0, s * size[1]]))
                    pieces.append(Piece(f"{label}/cap{int(s)}", joint, end, "sphere", (size[0],), rgba=rgba))
        elif kind == T.mjGEOM_MESH:
            mid = int(m.geom_dataid[g])
            v0, nv, f0, nf = m.mesh_vertadr[mid], m.mesh_vertnum[mid], m.mesh_faceadr[mid], m.mesh_facenum[mid]
            pieces.append(Piece(label, joint, placement, "mesh", vertices=np.array(m.mesh_vert[v0 : v0 + nv], float),
                                faces=np.array(m.mesh_face[f0 : f0 + nf]), rgba=rgba))
        elif kind == T.mjGEOM_PLANE:
            hx, hy = (s if s > 0 else 1.0 for s in size[:2])  # an infinite plane drawn 2 m wide
            pieces.append(Piece(label, joint, placement @ homogeneous(np.eye(3), np.array([0, 0, -5e-4])), "box",
                                (2 * hx, 2 * hy, 1e-3), rgba=rgba, ground=True))
        elif kind == T.mjGEOM_HFIELD:
            vertices, faces = _hfield(m, int(m.geom_dataid[g]))
            pieces.append(Piece(label, joint, placement, "mesh", vertices=vertices, faces=faces, rgba=rgba, ground=True))
        else:
            skipped.append(f"geom {label!r} (type {T(kind).name[7:].lower()}, no drawable shape)")
    notices += [f"left out {len(skipped)} geom(s): {'; '.join(skipped[:3])}"] if skipped else []
    return pieces, notices


def _compile_for_geoms(path: Path):
    """(compiled model, {body: number of its mesh geoms left out}, notices): MuJoCo's own compile of the file;
    when that fails (e.g. a mesh file is missing), the loader's (:func:`closed_loop.loaders.mjcf_compile.compile_mjcf`, which
    drops the mesh geoms of bodies with an explicit inertia); (None, {}, notice) when both fail."""
    import mujoco

    from closed_loop.errors import ClosedLoopError
    from closed_loop.loaders.mjcf_compile import compile_mjcf

    try:
        return mujoco.MjModel.from_xml_path(str(path)), {}, []
    except Exception as exc:  # noqa: BLE001 - MuJoCo's messages are several lines
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0].removeprefix("Error: ")
    try:
        m = compile_mjcf(path)
    except ClosedLoopError:
        return None, {}, [f"MuJoCo cannot compile '{path.name}' for its geoms ({reason})"]
    spec = mujoco.MjSpec.from_file(str(path))  # the bodies in the compiled order (world first)
    bodies = list(spec.bodies)
    wanted = np.bincount([bodies.index(g.parent) for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH],
                         minlength=m.nbody)
    kept = np.bincount(m.geom_bodyid[m.geom_type == mujoco.mjtGeom.mjGEOM_MESH], minlength=m.nbody)
    stripped = {b: int(wanted[b] - kept[b]) for b in range(m.nbody) if wanted[b] > kept[b]}
    n = sum(stripped.values())
    return m, stripped, [f"MuJoCo cannot compile '{path.name}' as it is ({reason}): its {n} mesh geom(s) are drawn "
                         "as their bodies' inertia boxes (same mass and principal moments)"]


def _stripped_mesh_boxes(mech, m, stripped: dict[int, int]) -> list[Piece]:
    """The inertia box of every body of compiled model ``m`` whose mesh geoms were left out."""
    from closed_loop.mujoco.coordinates import body_name

    out = []
    for b in sorted(stripped):
        where = (0, np.eye(4)) if b == 0 else frame_in_joint(mech.physics.model, body_name(m, b))
        if where is None:
            continue
        joint, body_in_joint = where
        q = m.body_iquat[b]
        R = pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()
        inertia = pin.Inertia(float(m.body_mass[b]), m.body_ipos[b], R @ np.diag(m.body_inertia[b]) @ R.T)
        box = inertia_box(f"{body_name(m, b)}/inertia", joint, pin.SE3(body_in_joint).act(inertia))
        out += [box] if box is not None else []
    return out


def _hfield(m, h: int) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of MuJoCo height field ``h``: ``nrow x ncol`` elevations in 0-1 scaled by
    ``size = (x, y, z_top, z_bottom)`` over ``[-x, x] x [-y, y]``, the grid's cells split in two triangles."""
    nr, nc = int(m.hfield_nrow[h]), int(m.hfield_ncol[h])
    x, y, z, _ = m.hfield_size[h]
    elevation = np.array(m.hfield_data[m.hfield_adr[h] : m.hfield_adr[h] + nr * nc]).reshape(nr, nc)
    gx, gy = np.meshgrid(np.linspace(-x, x, nc), np.linspace(-y, y, nr))
    vertices = np.stack([gx, gy, z * elevation], axis=-1).reshape(-1, 3)
    i = np.arange(nr * nc).reshape(nr, nc)[:-1, :-1].ravel()
    faces = np.concatenate([np.stack([i, i + 1, i + nc + 1], -1), np.stack([i, i + nc + 1, i + nc], -1)])
    return vertices, faces

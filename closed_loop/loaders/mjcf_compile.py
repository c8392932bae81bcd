r"""MuJoCo's compile of an MJCF file as the loader reads it (:mod:`.mjcf` builds the Pinocchio tree from it).

``mujoco.MjSpec.from_file``, then, before ``MjSpec.compile``: refusals visible in the spec (flexes, a negative
mass); what only draws removed (mesh geoms of bodies whose inertia is explicit, or of static bodies welded to the
world, whose inertia moves nothing; sensors, contact pairs, textures), so that a model whose mesh files are
missing loads unless a moving body's inertia comes from a mesh, which is refused naming the bodies and the file;
and, on request, the followers of rods with a ball at each end and of free bodies held at two points
(:mod:`.followers`). MuJoCo's parser and compiler errors become one line (a plugin the installed MuJoCo lacks is
named as such); its warnings are kept from the terminal and from its log file.
"""

from __future__ import annotations

import re
from pathlib import Path

import mujoco

from closed_loop.errors import MechanismError
from closed_loop.loaders.files import model_files


def _one_line(exc: Exception) -> str:
    """MuJoCo's (multi-line) error text as one line."""
    return "; ".join(p.strip() for p in str(exc).replace("|", "\n").splitlines() if p.strip())


def compile_mjcf(path: str | Path, spin_rods: bool = False) -> mujoco.MjModel:
    """MuJoCo's compiled model of ``path`` as this loader reads it (mesh geoms of explicit-inertia bodies
    and visual files dropped), or a one-line :class:`MechanismError`. MuJoCo's warnings (e.g. "XML contains
    a 'NaN'") are kept from the terminal and from its log file in the working folder; what they warn of
    is refused here in one line. ``spin_rods``: with a spin follower per rod with a ball at each end
    (:mod:`.spin_rods`)."""
    return compile_with_spins(path, spin_rods)[0]


def compile_with_spins(path: str | Path, spin_rods: bool = False) -> tuple[mujoco.MjModel, list[str]]:
    """(:func:`compile_mjcf`'s model, the names of the spin joints added: none unless ``spin_rods``)."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: None)
    try:
        return _compile(Path(path), spin_rods)
    finally:
        mujoco.set_mju_user_warning(previous)


def _compile(path: Path, spin_rods: bool) -> tuple[mujoco.MjModel, list[str]]:
    model_files(path)  # the file and its <include> tree are regular files (a FIFO would block MuJoCo's parser)
    try:
        path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise MechanismError(f"cannot read MJCF file '{path}': {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise MechanismError(f"MJCF file '{path}' is not UTF-8 text (byte {exc.start}): is it binary?") from None
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        text = _one_line(exc)
        if text.startswith("XML parse error"):
            raise MechanismError(f"MJCF file '{path}' is not valid XML ({text})") from None
        missing = _missing_plugin(text)
        if missing:
            raise MechanismError(f"MJCF file '{path}' needs the MuJoCo plugin {missing!r}, which the installed MuJoCo "
                                 f"({mujoco.__version__}) lacks ({text})") from None
        raise MechanismError(f"MJCF file '{path}': {text}") from None
    _check_spec(spec, path)
    _drop_visuals(spec)
    try:
        spins = _add_spin_followers(spec) if spin_rods else []
        return spec.compile(), spins
    except ValueError as exc:
        text = _one_line(exc)
        needed = _mesh_inertia(spec, text)
        if needed:
            raise MechanismError(f"MJCF file '{path}': {needed}, and the mass the file means cannot be known without "
                                 f"that file ({text})") from None
        raise MechanismError(f"MJCF file '{path}': {text}") from None


def _mesh_inertia(spec: mujoco.MjSpec, text: str) -> str | None:
    """When MuJoCo's error ``text`` is a mesh file it cannot open and moving bodies take their inertia from that
    mesh (no ``<inertial>``; the only mesh geoms left after :func:`_drop_visuals`), which bodies: one phrase."""
    found = re.search(r"Error opening file '([^']+)'", text)
    if not found:
        return None
    name = Path(found.group(1)).name
    meshes = {m.name for m in spec.meshes if Path(m.file).name == name}
    bodies = sorted({g.parent.name for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname in meshes})
    if not bodies:
        return None
    return (f"moving bod{'y' if len(bodies) == 1 else 'ies'} {', '.join(repr(b) for b in bodies)} "
            f"take{'s' if len(bodies) == 1 else ''} {'its' if len(bodies) == 1 else 'their'} inertia from mesh file "
            f"'{name}' (no <inertial>), which is missing")


def _add_spin_followers(spec: mujoco.MjSpec) -> list[str]:
    """A spin follower per rod with a ball at each end (:mod:`.spin_rods`); the names of their spin joints."""
    from closed_loop.loaders import followers

    return followers.add_all(spec)


def _missing_plugin(text: str) -> str | None:
    """The name of the plugin MuJoCo's error ``text`` says it cannot find (``plugin NAME not found``), else None."""
    found = re.search(r"plugin (\S+) not found", text)
    return found.group(1).strip("'\"") if found else None


def _check_spec(spec: mujoco.MjSpec, path: Path) -> None:
    """Refusals visible before compiling (what the compiler would accept but this loader cannot model)."""
    where = f"MJCF file '{path}'"
    if len(spec.flexes):
        raise MechanismError(f"{where}: <flex> / <flexcomp> is not supported (deformable bodies)")
    for body in spec.bodies[1:]:
        if body.explicitinertial and not body.mass >= 0.0:
            raise MechanismError(f"{where}: body {body.name!r}: <inertial mass> must be a finite number >= 0, "
                                 f"got {body.mass:g}")


def _drop_visuals(spec: mujoco.MjSpec) -> None:
    """Remove what only draws: mesh geoms of bodies with an explicit inertia (when the geoms do not override
    it) and of static bodies (welded to the world: their inertia moves nothing), then unused meshes and texture
    files. Sensors and contact pairs may name geoms: removed too."""
    keep_geoms = spec.compiler.inertiafromgeom == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE
    used: set[str] = set()
    for geom in list(spec.geoms):
        if geom.type != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        if is_static(geom.parent) or (not keep_geoms and geom.parent.explicitinertial):
            spec.delete(geom)
        else:
            used.add(geom.meshname)
    for element in [*spec.sensors, *spec.pairs, *spec.excludes, *spec.skins, *spec.textures]:
        spec.delete(element)
    for mesh in list(spec.meshes):
        if mesh.name not in used:
            spec.delete(mesh)
    for material in spec.materials:
        material.textures = [""] * len(material.textures)


def is_static(body) -> bool:
    """Whether the body (an ``MjsBody`` of a spec) is welded to the world: no joint between it and the world, no
    mocap body on the way. MuJoCo simulates nothing of it, so its inertia matters to no result."""
    while body.name != "world":
        if len(body.joints) or body.mocap:
            return False
        body = body.parent
    return True

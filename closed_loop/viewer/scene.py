r"""Meshcat scene of any closed-loop mechanism: the tree as :mod:`closed_loop` assembles it, its closures,
optionally MuJoCo's assembly of the same configuration as a wireframe, and a values panel per frame.

What is drawn (world frame, m):

* the model's visual geometry (:mod:`.geometry`), each piece under the node of its joint ``j``, whose
  transform per frame is :math:`{}^0M_j` (``pin.forwardKinematics`` of the assembled configuration);
* a grey skeleton: a rod from every joint's origin to its parent joint's (the world origin for a root
  joint) and to every closure frame it carries, and a dark ball at every joint, so that a model without
  geometry (drawn as translucent inertia boxes) still shows its loops;
* each closure's two frames as axis triads (x red, y green, z blue) and its residual as a red rod from
  ``frame_a``'s origin to ``frame_b``'s, of zero length (invisible) when the closure holds;
* with ``ghost`` (:func:`mujoco_ghost`): a magenta wireframe cube around every joint ball (and the model's
  own pieces, when it has some, as magenta wireframes) placed where MuJoCo's own assembly
  (:mod:`closed_loop.mujoco`) puts each joint, so a branch or frame mismatch shows as an offset.

A rod from :math:`a` to :math:`b` is meshcat's unit cylinder (axis y, height 1) under the affine map whose
y column is :math:`b - a` and whose other columns are orthonormal to it, centred at :math:`(a + b)/2`.
Several frames become a meshcat animation (clip time = t - t[0], s); :func:`populate` also hands the values
panel its per-frame text (offline page: :class:`closed_loop.viewer.page.OfflineWindow`; live:
:class:`LiveViewer`). The camera (:func:`closed_loop.viewer.camera.fit_camera`) frames every piece over all frames.
"""

from __future__ import annotations

import contextlib
import io
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation

from closed_loop.viewer.camera import fit_camera
from closed_loop.viewer.pieces import INERTIA_RGBA, Piece

ROOT = "mechanism"
GHOST_COLOR = 0xFF00FF  #: magenta
GAP_COLOR = 0xE01010
ROD_COLOR = 0x707070
JOINT_COLOR = 0x303030
BACKGROUND = ([0.98, 0.98, 0.98], [0.72, 0.75, 0.80])
VIEW_DIRECTION = (35.0, 25.0)  #: camera azimuth, elevation, deg
CAMERA_MARGIN = 0.08  #: free fraction of the half-frame around the mechanism
_Y_TO_Z = pin.utils.rotate("x", np.pi / 2)  # meshcat's cylinder axis (y) onto the piece's z


@dataclass(frozen=True)
class Frames:
    """What the scene shows, per frame (n frames): times t (n,) s, assembled configurations q (n, nq), the
    ghost's joint placements (n, njoints, 4, 4) or None, and one panel text per frame."""

    t: np.ndarray
    q: np.ndarray
    ghost: np.ndarray | None
    texts: list[str]

    def __len__(self) -> int:
        return len(self.t)


def _rgb(rgba) -> int:
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _geometry(p: Piece):
    """(meshcat geometry, transform 4x4 from the piece's frame to the geometry's)."""
    if p.kind == "box":
        return mg.Box(list(p.size)), np.eye(4)
    if p.kind == "sphere":
        return mg.Sphere(p.size[0]), np.eye(4)
    if p.kind == "ellipsoid":
        return mg.Ellipsoid(list(p.size)), np.eye(4)
    if p.kind == "cylinder":
        T = np.eye(4)
        T[:3, :3] = _Y_TO_Z
        return mg.Cylinder(p.size[1], p.size[0]), T
    return mg.TriangularMeshGeometry(p.vertices, p.faces), np.eye(4)


def rod(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The affine map (4x4) of meshcat's unit cylinder onto the rod from ``a`` to ``b`` (module docstring)."""
    d = b - a
    T = np.eye(4)
    T[:3, 3] = 0.5 * (a + b)
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        T[:3, :3] = 0.0
        return T
    u = d / n
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    T[:3, 0], T[:3, 1], T[:3, 2] = e1, d, np.cross(e1, u)
    return T


class MechanismScene:
    """A :class:`~closed_loop.ClosedLoopMechanism` drawn in a ``meshcat.Visualizer`` (module docstring)."""

    def __init__(self, vis, mech, pieces: list[Piece], ghost: bool = False) -> None:
        self.vis, self.mech, self.pieces = vis, mech, pieces
        model = mech.physics.model
        self.data = model.createData()
        q0 = mech.q_reference
        pin.framesForwardKinematics(model, self.data, q0)
        origins = np.array([self.data.oMi[j].translation for j in range(model.njoints)])
        self.size = max(float(np.ptp(origins, axis=0).max()), 0.05)  # m, the scale of rods and triads
        bare = all(p.rgba == INERTIA_RGBA for p in pieces)  # no geometry of its own: a thicker skeleton
        radius = (0.012 if bare else 0.005) * self.size
        self.rods: list[tuple[str, str]] = []  # ("joint", j) or ("frame", f) endpoints, per rod
        for j in range(1, model.njoints):
            self.rods.append((("joint", int(model.parents[j])), ("joint", j)))
        self.closure_frames = [(model.getFrameId(c.frame_a), model.getFrameId(c.frame_b)) for c in mech.closures
                               if c.frame_a is not None]  # couplings (joint space) have no frames
        for fa, fb in self.closure_frames:
            for f in (fa, fb):
                self.rods.append((("joint", int(model.frames[f].parentJoint)), ("frame", f)))
        for k in range(len(self.rods)):
            vis[f"{ROOT}/rods/{k}"].set_object(mg.Cylinder(1.0, radius), mg.MeshLambertMaterial(color=ROD_COLOR))
        self._ghost_pieces = ghost and not bare  # translucent inertia boxes: the ghost's joint cages say enough
        for j in range(1, model.njoints):
            vis[f"{ROOT}/joints/{j}/joint"].set_object(mg.Sphere(2.5 * radius), mg.MeshLambertMaterial(color=JOINT_COLOR))
            if ghost:  # a cage around each joint ball, at the pose MuJoCo gives the joint
                vis[f"{ROOT}/ghost/{j}/joint"].set_object(mg.Box([8.0 * radius] * 3),
                                                          mg.MeshBasicMaterial(color=GHOST_COLOR, wireframe=True))
        for p in pieces:
            geometry, local = _geometry(p)
            material = mg.MeshLambertMaterial(color=_rgb(p.rgba), opacity=float(p.rgba[3]),
                                              transparent=bool(p.rgba[3] < 1.0))
            node = vis[f"{ROOT}/joints/{p.joint}/{_node(p.name)}"]
            node.set_object(geometry, material)
            node.set_transform(p.placement @ local)
            if self._ghost_pieces and not p.ground:
                g = vis[f"{ROOT}/ghost/{p.joint}/{_node(p.name)}"]
                g.set_object(geometry, mg.MeshBasicMaterial(color=GHOST_COLOR, wireframe=True))
                g.set_transform(p.placement @ local)
        for i in range(len(self.closure_frames)):
            for side in ("a", "b"):
                triad(vis, f"{ROOT}/closures/{i}/{side}", 0.12 * self.size, 0.5 * radius)
            vis[f"{ROOT}/closures/{i}/gap"].set_object(mg.Cylinder(1.0, 1.5 * radius),
                                                       mg.MeshLambertMaterial(color=GAP_COLOR))
        self.ghost = ghost
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        vis["/Background"].set_property("top_color", BACKGROUND[0])
        vis["/Background"].set_property("bottom_color", BACKGROUND[1])

    def placements(self, q: np.ndarray, ghost: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """World transforms (4x4) of every moving node at configuration ``q`` (and the ghost's joint poses)."""
        model, data = self.mech.physics.model, self.data
        pin.framesForwardKinematics(model, data, q)
        out = {f"{ROOT}/joints/{j}": data.oMi[j].homogeneous for j in range(1, model.njoints)}

        def point(end):
            kind, i = end
            return (data.oMi[i] if kind == "joint" else data.oMf[i]).translation

        for k, (a, b) in enumerate(self.rods):
            out[f"{ROOT}/rods/{k}"] = rod(point(a), point(b))
        for i, (fa, fb) in enumerate(self.closure_frames):
            out[f"{ROOT}/closures/{i}/a"] = data.oMf[fa].homogeneous
            out[f"{ROOT}/closures/{i}/b"] = data.oMf[fb].homogeneous
            out[f"{ROOT}/closures/{i}/gap"] = rod(data.oMf[fa].translation, data.oMf[fb].translation)
        if self.ghost and ghost is not None:
            for j in range(1, model.njoints):
                out[f"{ROOT}/ghost/{j}"] = ghost[j]
        return out

    def outline(self, q: np.ndarray) -> np.ndarray:
        """Points (k, 3), m, world frame, on every piece and joint origin at configuration ``q``."""
        model, data = self.mech.physics.model, self.data
        pin.framesForwardKinematics(model, data, q)
        pts = [np.array([data.oMi[j].translation for j in range(model.njoints)])]
        for p in self.pieces:
            if not p.ground:
                M = data.oMi[p.joint]
                pts.append(p.outline() @ M.rotation.T + M.translation)
        return np.concatenate(pts)

    def fit_camera(self, frames: Frames) -> None:
        """Aim the camera at every piece over (up to 50 of) the frames."""
        pick = np.unique(np.linspace(0, len(frames) - 1, min(len(frames), 50)).round().astype(int))
        points = np.concatenate([self.outline(frames.q[i]) for i in pick])
        self.camera = fit_camera(points, *VIEW_DIRECTION, margin=CAMERA_MARGIN, centred=True)
        self.camera.apply(self.vis, ROOT)

    def show(self, frames: Frames, i: int = 0) -> None:
        for path, T in self.placements(frames.q[i], None if frames.ghost is None else frames.ghost[i]).items():
            self.vis[path].set_transform(T)

    def animate(self, frames: Frames, play: bool = True, repetitions: int = 1) -> Animation:
        anim = Animation(default_framerate=1)  # frame "numbers" are times in s
        for i in range(len(frames)):
            frame = anim.at_frame(self.vis, float(frames.t[i] - frames.t[0]))
            for path, T in self.placements(frames.q[i], None if frames.ghost is None else frames.ghost[i]).items():
                frame[path].set_transform(T)
        self.show(frames, 0)
        self.vis.set_animation(anim, play=play, repetitions=repetitions)
        return anim


def _node(name: str) -> str:
    return name.replace("/", "_") or "piece"


def triad(vis, path: str, length: float, radius: float) -> None:
    """Three cylinders along x (red), y (green), z (blue) from the origin of node ``path``."""
    turns = [pin.utils.rotate("z", -np.pi / 2), np.eye(3), _Y_TO_Z]
    for k, (name, color) in enumerate(zip("xyz", (0xE02020, 0x20A020, 0x2040E0))):
        node = vis[f"{path}/{name}"]
        node.set_object(mg.Cylinder(length, radius), mg.MeshLambertMaterial(color=color))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = turns[k], 0.5 * length * np.eye(3)[k]
        node.set_transform(T)


def mujoco_ghost(mech, qi: np.ndarray) -> np.ndarray:
    """Joint placements (n, njoints, 4, 4), world frame, of MuJoCo's own assembly (:mod:`closed_loop.mujoco`,
    one body per joint) at independent coordinates ``qi`` (n, ni_q)."""
    import mujoco

    from closed_loop import mujoco as clm
    from closed_loop.mujoco import kinematics

    mm = clm.build(mech)
    qpos = np.asarray(kinematics.assemble(mm, qi)).reshape(len(qi), -1)  # MuJoCo's qpos
    model = mech.physics.model
    bodies = [mujoco.mj_name2id(mm.compiled.model, mujoco.mjtObj.mjOBJ_BODY, model.names[j]) for j in range(model.njoints)]
    out = np.tile(np.eye(4), (len(qi), model.njoints, 1, 1))
    d = mujoco.MjData(mm.compiled.model)
    for i, x in enumerate(qpos):
        d.qpos[:] = x
        mujoco.mj_kinematics(mm.compiled.model, d)
        for j, b in enumerate(bodies[1:], start=1):
            out[i, j, :3, :3], out[i, j, :3, 3] = d.xmat[b].reshape(3, 3), d.xpos[b]
    return out


def populate(vis, mech, pieces: list[Piece], frames: Frames, repetitions: int = 1) -> MechanismScene:
    """Draw ``frames`` into ``vis``: one pose, or an animation (playing) when there are several, and give the
    values panel its texts when the window takes them (``set_overlay``)."""
    scene = MechanismScene(vis, mech, pieces, ghost=frames.ghost is not None)
    scene.fit_camera(frames)
    if len(frames) > 1:
        scene.animate(frames, play=True, repetitions=repetitions)
    else:
        scene.show(frames, 0)
    set_overlay = getattr(vis.window, "set_overlay", None)
    if set_overlay is not None:
        set_overlay(frames.t - frames.t[0], frames.texts)
    return scene


def static_page(mech, pieces: list[Piece], frames: Frames, title: str = "closed-loop view") -> str:
    """The self-contained HTML page of the scene with the per-frame values panel (no network needed)."""
    from closed_loop.viewer.page import OfflineWindow

    vis = meshcat.Visualizer(window=OfflineWindow(title))
    populate(vis, mech, pieces, frames, repetitions=1000)
    return vis.static_html()


class LiveViewer:
    """A meshcat server on 127.0.0.1 only (:mod:`closed_loop.viewer.server`) and a client; ``close()`` stops it."""

    def __init__(self) -> None:
        from closed_loop.viewer.server import LoopbackServer, LoopbackWindow

        self.server = LoopbackServer()
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
                self.vis = meshcat.Visualizer(window=LoopbackWindow(self.server.zmq_url))
        except Exception:
            self.server.close()
            raise
        self.url: str = self.server.web_url

    @property
    def process(self):
        """The server's child process."""
        return self.server.process

    def close(self) -> None:
        self.vis.window.zmq_socket.close(linger=0)
        self.server.close()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def serve_until_interrupted(wait: Callable[[], None] | None = None) -> None:
    """Block in ``wait`` (default :func:`wait_until_interrupted`) until Ctrl-C or SIGTERM (``kill``, raised
    as a KeyboardInterrupt meanwhile), then say that the meshcat server stops (the caller closes it)."""

    def interrupt(signum, frame) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        (wait or wait_until_interrupted)()
    except KeyboardInterrupt:
        print("stopped the meshcat server")
    finally:
        signal.signal(signal.SIGTERM, previous)


def wait_until_interrupted(poll_s: float = 0.5) -> None:
    """Block until Ctrl-C (KeyboardInterrupt propagates to the caller)."""
    while True:
        time.sleep(poll_s)

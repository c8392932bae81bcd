r"""Meshcat scene of the 3PPS: the mechanism as Pinocchio assembles it, with the closed-form ghost.

For each shown sample of active joints :math:`q_a` (m) the Pinocchio model
(:class:`pps3_pin.pinocchio_model.PinocchioModel`) assembles the tree - sliders,
flexures and the free-flying platform, :math:`q \in \mathbb R^{13}` - and its
inverse dynamics gives the active forces :math:`\tau` (N, along +z) and the
sphere joint forces (N). The visuals of the generated URDF are drawn where
Pinocchio places them (``pinocchio.visualize.MeshcatVisualizer``); the base
frame B and the platform frame M are axis triads (x red, y green, z blue). The
closed-form pose of Eqs. (5)-(12) (:func:`pps3_pin.kinematics.platform_pose`) is
overlaid as a larger translucent magenta ghost disc with ghost balls at the
closed-form sphere centres :math:`r e_i` (frame M): where the models agree the
ghost rim rings the platform evenly and the ghost balls sit on the red spheres.

Trajectories become a meshcat animation (``meshcat.animation.Animation``, clip
time = sample time - first sample time, s). The values of each frame are in
:func:`frame_text` (the text panel of the static page) and :func:`frame_columns`.
"""

from __future__ import annotations

import contextlib
import io
import logging
import time
from dataclasses import dataclass

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from pps3_pin import dynamics, kinematics
from pps3_pin.params import leg_directions
from pps3_pin.pinocchio_model import PinocchioModel, quaternion_matrix
from pps3_pin.urdf import generate_urdf

from .camera import Camera, fit_camera
from .meshcat_page import OfflineWindow

logger = logging.getLogger(__name__)

ROOT = "pps3"
GHOST = "pps3/ghost"
PLATFORM_FRAME = "pps3/triads/platform"  # not pps3/frames: MeshcatVisualizer hides that group
BACKGROUND = ([0.98, 0.98, 0.98], [0.72, 0.75, 0.80])  #: top and bottom colours, RGB in 0-1
GHOST_COLOR, GHOST_OPACITY = 0xFF00FF, 0.35
VIEW_DIRECTION = (10.0, 28.0)  #: camera azimuth, elevation, deg


@dataclass(frozen=True)
class States:
    """What the scene shows, per frame (n frames), SI units."""

    t: np.ndarray  #: sample times, s, (n,)
    qa: np.ndarray  #: active joints, m, (n, 3)
    q: np.ndarray  #: Pinocchio tree configurations, (n, 13)
    qp: np.ndarray  #: passive joints of the Pinocchio assembly, m, (n, 3)
    P: np.ndarray  #: Pinocchio platform position B_P_M, m, (n, 3)
    R_ghost: np.ndarray  #: closed-form B_R_M, (n, 3, 3)
    P_ghost: np.ndarray  #: closed-form B_P_M, m, (n, 3)
    ghost_offset: np.ndarray  #: largest distance between the models' sphere centres, m, (n,)
    flexure: np.ndarray  #: flexure forces -k_i q_pi on the passive joints, N, (n, 3)
    tau: np.ndarray | None  #: Pinocchio active forces, N, (n, 3); None without dqa, ddqa
    tau_closed_form: np.ndarray | None  #: closed-form active forces, N, (n, 3)
    sphere_force: np.ndarray | None  #: magnitude of each sphere joint force (Pinocchio), N, (n, 3)
    static: bool = False  #: forces of poses held still (dqa = ddqa = 0)

    def __len__(self) -> int:
        return len(self.t)


def compute_states(model: PinocchioModel, t: np.ndarray, qa: np.ndarray, dqa: np.ndarray | None = None,
                   ddqa: np.ndarray | None = None, static: bool = False) -> States:
    """Assemble the tree at samples ``qa`` (n, 3), m, and evaluate both models (forces need dqa, ddqa)."""
    p = model.params
    qa = np.atleast_2d(np.asarray(qa, dtype=float))
    q = model.assemble(qa)
    tree = model.mechanism.model
    ff = q[:, _idx_q(tree, "platform") : _idx_q(tree, "platform") + 7]  # (P, quaternion x y z w) of M
    R, P = quaternion_matrix(ff[:, 3:]), ff[:, :3].copy()
    R_g, P_g = kinematics.platform_pose(qa, p)
    local = p.r * leg_directions()  # sphere centres in frame M, rows
    offset = np.einsum("nij,kj->nki", R - R_g, local) + (P - P_g)[:, None, :]
    tau = tau_cf = sphere = None
    if dqa is not None and ddqa is not None:
        tau, forces = model.inverse_dynamics_with_sphere_forces(qa, dqa, ddqa)
        sphere = np.linalg.norm(forces, axis=-1)
        tau_cf = dynamics.inverse_dynamics(qa, dqa, ddqa, p)
    qp = q[:, [_idx_q(tree, f"passive_{i}") for i in (1, 2, 3)]]
    return States(t=np.asarray(t, dtype=float).reshape(-1), qa=qa, q=q, qp=qp, P=P, R_ghost=R_g, P_ghost=P_g,
                  ghost_offset=np.linalg.norm(offset, axis=-1).max(axis=-1), flexure=-p.stiffness * qp,
                  tau=tau, tau_closed_form=tau_cf, sphere_force=sphere, static=static)


def _idx_q(tree: pin.Model, joint: str) -> int:
    return tree.joints[tree.getJointId(joint)].idx_q


def _homogeneous(R: np.ndarray, P: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, P
    return T


def _axis_rotation(axis: int) -> np.ndarray:
    """Rotation taking meshcat's cylinder axis (local y) to world axis ``axis`` (0 x, 1 y, 2 z)."""
    return [pin.utils.rotate("z", -np.pi / 2), np.eye(3), pin.utils.rotate("x", np.pi / 2)][axis]


def _triad(vis, path: str, length: float, radius: float) -> None:
    """Three cylinders along x (red), y (green), z (blue) from the origin of node ``path``."""
    for k, (name, color) in enumerate(zip("xyz", (0xE02020, 0x20A020, 0x2040E0))):
        node = vis[f"{path}/{name}"]
        node.set_object(mg.Cylinder(length, radius), mg.MeshLambertMaterial(color=color))
        node.set_transform(_homogeneous(_axis_rotation(k), 0.5 * length * np.eye(3)[k]))


class MechanismScene:
    """The 3PPS drawn in a ``meshcat.Visualizer`` (live or :class:`~comparisons.meshcat_page.OfflineWindow`)."""

    def __init__(self, vis, model: PinocchioModel, camera: Camera | None = None) -> None:
        self.vis, self.model, p = vis, model, model.params
        self.geometry = pin.buildGeomFromUrdfString(model.mechanism.model, generate_urdf(p), pin.GeometryType.VISUAL)
        self.viz = MeshcatVisualizer(model.mechanism.model, None, self.geometry)
        self.viz.initViewer(viewer=vis)
        self.viz.loadViewerModel(rootNodeName=ROOT)
        _triad(vis, "pps3/triads/base", 1.5 * p.r, 0.04 * p.r)
        _triad(vis, PLATFORM_FRAME, 1.8 * p.r, 0.04 * p.r)
        ghost = mg.MeshLambertMaterial(color=GHOST_COLOR, transparent=True, opacity=GHOST_OPACITY)
        vis[f"{GHOST}/disc"].set_object(mg.Cylinder(0.02 * p.r, 1.3 * p.r), ghost)
        vis[f"{GHOST}/disc"].set_transform(_homogeneous(_axis_rotation(2), np.zeros(3)))
        for i, e in enumerate(leg_directions(), start=1):
            vis[f"{GHOST}/ball_{i}"].set_object(mg.Sphere(0.16 * p.r), ghost)
            vis[f"{GHOST}/ball_{i}"].set_transform(_homogeneous(np.eye(3), p.r * e))
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        vis["/Background"].set_property("top_color", BACKGROUND[0])
        vis["/Background"].set_property("bottom_color", BACKGROUND[1])
        self.camera = camera or fit_camera(self.outline(self.model.assemble(np.zeros(3))), *VIEW_DIRECTION)
        self.camera.apply(vis, ROOT)

    def placements(self, q: np.ndarray, R_ghost: np.ndarray, P_ghost: np.ndarray) -> dict[str, np.ndarray]:
        """World transforms (4x4) of every moving node for tree configuration ``q`` and the ghost pose."""
        viz = self.viz
        pin.forwardKinematics(viz.model, viz.data, q)
        pin.updateFramePlacements(viz.model, viz.data)
        pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
        out = {viz.getViewerNodeName(g, pin.GeometryType.VISUAL): viz.visual_data.oMg[k].homogeneous
               for k, g in enumerate(viz.visual_model.geometryObjects)}
        out[PLATFORM_FRAME] = viz.data.oMf[viz.model.getFrameId("platform", pin.FrameType.BODY)].homogeneous
        out[GHOST] = _homogeneous(R_ghost, P_ghost)
        return out

    def outline(self, q: np.ndarray) -> np.ndarray:
        """Points (n, 3), m, on the outline of every visual at configuration ``q`` (for the camera fit)."""
        self.placements(q, np.eye(3), np.zeros(3))
        pts = []
        ring = np.stack([np.cos(np.linspace(0, 2 * np.pi, 24)), np.sin(np.linspace(0, 2 * np.pi, 24))], axis=-1)
        for k, g in enumerate(self.geometry.geometryObjects):
            M, G = self.viz.visual_data.oMg[k], g.geometry
            if hasattr(G, "halfSide"):
                local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * G.halfSide
            elif hasattr(G, "halfLength"):
                local = np.concatenate([np.c_[G.radius * ring, np.full(24, h)] for h in (-G.halfLength, G.halfLength)])
            else:
                local = np.concatenate([np.eye(3), -np.eye(3)]) * G.radius
            pts.append(local @ M.rotation.T + M.translation)
        return np.concatenate(pts)

    def show(self, states: States, i: int = 0) -> None:
        """Place the scene at frame ``i``."""
        for path, T in self.placements(states.q[i], states.R_ghost[i], states.P_ghost[i]).items():
            self.vis[path].set_transform(T)

    def animate(self, states: States, play: bool = True, repetitions: int = 1) -> Animation:
        """Set a meshcat animation through every frame (clip time t - t[0], s); returns it."""
        anim = Animation(default_framerate=1)  # frame "numbers" are then times in s
        for i in range(len(states)):
            frame = anim.at_frame(self.vis, float(states.t[i] - states.t[0]))
            for path, T in self.placements(states.q[i], states.R_ghost[i], states.P_ghost[i]).items():
                frame[path].set_transform(T)
        self.show(states, 0)
        self.vis.set_animation(anim, play=play, repetitions=repetitions)
        return anim


def frame_columns(states: States) -> dict[str, np.ndarray]:
    """Per-frame values as named columns (units in the names), for a CSV table."""
    cols: dict[str, np.ndarray] = {"t_s": states.t}
    groups = [("qa", "m", states.qa), ("qp", "m", states.qp), ("tau", "N", states.tau),
              ("tau_closed_form", "N", states.tau_closed_form), ("flexure", "N", states.flexure),
              ("sphere_force", "N", states.sphere_force)]
    for name, unit, arr in groups:
        if arr is not None:
            cols.update({f"{name}{i + 1}_{unit}": arr[:, i] for i in range(3)})
    cols["ghost_offset_m"] = states.ghost_offset
    return cols


def _num(x: float, fmt: str) -> str:
    return format(float(np.round(x, 12)) + 0.0, fmt)  # never "-0.000"


def frame_text(states: States, i: int) -> str:
    """The values of frame ``i`` as a small fixed-width table (SI units; Pinocchio unless "closed form")."""
    s = states
    head = "static pose" if s.static else f"t = {s.t[i]:.3f} s, frame {i + 1}/{len(s)}"
    lines = [f"3PPS as Pinocchio assembles it; {head}",
             f"{'leg':<3}{'qa (m)':>9}{'qp (m)':>11}{'tau (N)':>9}{'flex (N)':>9}{'|Fs| (N)':>9}"]
    for k in range(3):
        tau = _num(s.tau[i, k], "9.3f") if s.tau is not None else f"{'n/a':>9}"
        fs = _num(s.sphere_force[i, k], "9.3f") if s.sphere_force is not None else f"{'n/a':>9}"
        lines.append(f"{k + 1:<3}{_num(s.qa[i, k], '9.6f')}{_num(s.qp[i, k], '11.2e')}{tau}"
                     f"{_num(s.flexure[i, k], '9.3f')}{fs}")
    if s.tau_closed_form is not None:
        lines.append("closed-form tau (N): " + " ".join(_num(x, ".3f") for x in s.tau_closed_form[i]))
    else:
        lines.append("forces need the dqa1..3 and ddqa1..3 columns")
    lines.append("platform P (m): " + " ".join(_num(x, ".6f") for x in s.P[i]))
    lines.append(f"closed-form ghost offset: {s.ghost_offset[i]:.1e} m")
    return "\n".join(lines)


def summary(states: States, max_rows: int = 11) -> str:
    """The printed table: :func:`frame_text` for one frame, else every k-th frame (at most ``max_rows``)."""
    s = states
    if len(s) == 1:
        return frame_text(s, 0)
    rows = np.unique(np.linspace(0, len(s) - 1, min(max_rows, len(s))).round().astype(int))
    cols = [("t (s)", s.t[:, None], "8.3f")] + [(f"qa{k} (m)", s.qa[:, k - 1 : k], "10.6f") for k in (1, 2, 3)]
    cols += [(f"qp{k} (m)", s.qp[:, k - 1 : k], "11.2e") for k in (1, 2, 3)]
    if s.tau is not None:
        cols += [(f"tau{k} (N)", s.tau[:, k - 1 : k], "10.3f") for k in (1, 2, 3)]
    width = [max(len(name) + 1, len(_num(0.0, fmt))) for name, _, fmt in cols]
    lines = ["".join(f"{name:>{w}}" for (name, _, _), w in zip(cols, width))]
    for i in rows:
        lines.append("".join(f"{_num(a[i, 0], fmt):>{w}}" for (_, a, fmt), w in zip(cols, width)))
    tail = f"{len(s)} frames; closed-form ghost offset <= {s.ghost_offset.max():.1e} m"
    if s.tau is not None:
        tail += f"; max |tau - tau closed form| = {np.abs(s.tau - s.tau_closed_form).max():.2e} N"
    else:
        tail += "; forces need the dqa1..3 and ddqa1..3 columns"
    return "\n".join(lines + [tail])


def frame_indices(t: np.ndarray, rate_hz: float = 25.0) -> np.ndarray:
    """Indices of the samples nearest to times t[0] + k / rate_hz (all samples if sparser), increasing."""
    t = np.asarray(t, dtype=float)
    grid = np.arange(t[0], t[-1] + 0.5 / rate_hz, 1.0 / rate_hz)
    idx = np.clip(np.searchsorted(t, grid), 0, len(t) - 1)
    prev = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[prev] - grid) <= np.abs(t[idx] - grid), prev, idx)
    return np.unique(np.append(idx, len(t) - 1))


def populate(vis, model: PinocchioModel, states: States, repetitions: int = 1) -> MechanismScene:
    """Draw ``states`` into ``vis``: one pose, or an animation (playing) when there are several frames."""
    scene = MechanismScene(vis, model)
    if len(states) > 1:
        scene.animate(states, play=True, repetitions=repetitions)
    else:
        scene.show(states, 0)
    return scene


def static_page(model: PinocchioModel, states: States, title: str = "pps3 view") -> str:
    """The self-contained HTML page of the scene (meshcat's ``static_html()``) with the per-frame text panel."""
    window = OfflineWindow(title)
    vis = meshcat.Visualizer(window=window)
    populate(vis, model, states, repetitions=1000)
    window.set_overlay(states.t - states.t[0], [frame_text(states, i) for i in range(len(states))])
    return vis.static_html()


class LiveViewer:
    """A meshcat server on 127.0.0.1 (a child process); ``close()`` (or ``with``) stops it."""

    def __init__(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
            self.vis = meshcat.Visualizer()
        self.url: str = self.vis.url()

    @property
    def process(self):
        return self.vis.window.server_proc

    def close(self) -> None:
        proc = self.process
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        self.vis.window.zmq_socket.close(linger=0)

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def wait_until_interrupted(poll_s: float = 0.5) -> None:
    """Block until Ctrl-C (KeyboardInterrupt propagates to the caller)."""
    while True:
        time.sleep(poll_s)

r"""Report section: MuJoCo's forward simulation driven by the closed-form forces, and what its soft
constraints do to the motion.

The closed-form forces :math:`\tau_{cf}(t)` of the paper trajectory (Eqs. 52-54, 4 s, 1 ms samples) drive
MuJoCo's forward simulation (RK4, :mod:`closed_loop.mujoco.simulate`) open loop, as a simulator user
would run it: first at MuJoCo's **default** constraint settings (solref 0.02 s, solimp 0.9 / 0.95),
then with the constraints hardened step by step (smaller time constant ``tc``, impedance
``d -> 0.9999``, step ``min(1 ms, tc/2)``: MuJoCo needs ``tc >= 2 step``). Two errors come out:

* joint error :math:`q_{a,mj}(t) - q_a(t)` (m), the replayed motion against the trajectory;
* force error :math:`\tau_{cf}(q_{a,mj}, \dot q_{a,mj}, \ddot q_{a,mj}) - \tau_{cf}(t)` (N): the force the
  exact model needs for MuJoCo's motion minus the force that drove it, with :math:`\ddot q_{a,mj}`
  MuJoCo's own (soft-constraint) acceleration.

Both measure the simulator's softness (its equalities are damped springs, time constant ``tc``,
impedance ``d``, that let the closures open), not the model: MuJoCo's *inverse* dynamics (a hard KKT
solve on the same tree) agrees with the closed form to rounding on the same trajectory. This is not the
paper's SOLIDWORKS comparison (an inverse-dynamics comparison of two different models), and no number
here is set against it. :func:`softness_study` computes a :class:`SoftnessStudy`; :func:`render` draws
and writes it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import closed_loop.mujoco as clm
from closed_loop.mujoco import kinematics
from closed_loop.mujoco import simulate as mjs
from pps3_pin.closed_form import dynamics
from pps3_pin.engines.mujoco import MujocoModel
from pps3_pin.mechanism.params import Params
from pps3_pin.mechanism.trajectory import paper_trajectory

from comparisons.report import figures as F
from comparisons.report import progress as P
from comparisons.report.section import Section, fmt, md_table

#: (label, settings) of the hardness study, from MuJoCo's default to the hardened replay setting
STUDY = (
    ("default", clm.DEFAULT),
    ("tc 2 ms", clm.ConstraintSettings(timeconst=2e-3)),
    ("d 0.9999", clm.ConstraintSettings(dmin=0.9999, dmax=0.9999)),
    ("tc 2 ms, d 0.9999", clm.ConstraintSettings(timeconst=2e-3, dmin=0.9999, dmax=0.9999)),
    ("tc 0.2 ms, d 0.9999 (hardened)", clm.HARDENED),
)


@dataclass(frozen=True)
class SoftnessRun:
    """One replay at one constraint setting, at the trajectory's sample times."""

    label: str
    settings: clm.ConstraintSettings
    step_s: float  #: RK4 step, s
    force_error: np.ndarray  #: (n, 3), N
    joint_error: np.ndarray  #: (n, 3), m
    closure_m: float  #: largest closure opening, m

    @property
    def force_mae(self) -> float:
        """Mean |force error| over samples and joints, N."""
        return float(np.abs(self.force_error).mean())


@dataclass(frozen=True)
class SoftnessStudy:
    """The replays of :data:`STUDY` and the hard-constraint inverse-dynamics check."""

    t: np.ndarray  #: s
    runs: tuple[SoftnessRun, ...]  #: in the order of :data:`STUDY`, MuJoCo's default first
    inverse_dynamics_diff: float  #: largest |MuJoCo inverse dynamics - closed form| (every 10th sample), N
    stiffness: float  #: leg 1's flexure stiffness, N/m
    seconds: float  #: wall time of the study, s


def softness_run(mj: MujocoModel, tr, tau: np.ndarray, label: str, settings: clm.ConstraintSettings) -> SoftnessRun:
    """Replay ``tau`` (n, 3) N of trajectory ``tr`` at ``settings``; joint and force errors on the samples."""
    eng = mj.engine
    step = min(1e-3, settings.timeconst / 2.0)
    qpos0, qvel0, _ = kinematics.complete(eng, tr.qa[0], tr.dqa[0], None)  # MuJoCo's coordinates
    run = mjs.replay(eng, tr.t, tau, qpos0, qvel0, step, settings)
    every = round((tr.t[1] - tr.t[0]) / step)
    rows = slice(None, None, every)  # the replay's states at the trajectory's sample times
    qa, dqa, ddqa = (x[rows][:, eng.split.act_dof if x is not run.qpos else eng.split.act_qpos]
                     for x in (run.qpos, run.qvel, run.qacc))
    force_error = dynamics.inverse_dynamics(qa, dqa, ddqa, mj.params) - tau
    return SoftnessRun(label, settings, step, force_error, qa - tr.qa, float(run.closure_residual.max()))


def softness_study(params: Params) -> SoftnessStudy:
    """Every replay of :data:`STUDY` and MuJoCo's inverse dynamics on the paper trajectory."""
    start = time.perf_counter()
    mj = MujocoModel(params)
    tr = paper_trajectory(params)
    tau = dynamics.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params)
    sub = slice(None, None, 10)
    id_diff = float(np.abs(mj.inverse_dynamics(tr.qa[sub], tr.dqa[sub], tr.ddqa[sub]) - tau[sub]).max())
    runs = []
    for label, settings in STUDY:
        P.say(f"forward replay at {label} constraints")
        runs.append(softness_run(mj, tr, tau, label, settings))
    return SoftnessStudy(tr.t, tuple(runs), id_diff, float(params.stiffness[0]), time.perf_counter() - start)


def _setting_label(r: SoftnessRun) -> str:
    return f"tc {r.settings.timeconst * 1e3:g} ms\nd {r.settings.dmax:g}"


def _figure(out_dir: Path, d: SoftnessStudy) -> Path:
    fig, ax = F.new_figure(3, 1, "MuJoCo's forward simulation of the closed-form forces", size=(8.0, 8.4),
                           sharex=False)
    default = d.runs[0]
    for i in range(3):
        ax[0, 0].plot(d.t, default.force_error[:, i], color=F.LEG_COLOURS[i], lw=0.8, label=f"joint {i + 1}")
    ax[0, 0].set_title("force error at MuJoCo's default constraints (tc 20 ms, d 0.95)", fontsize=9)
    F.label(ax[0, 0], "time t (s)", "force error (N)", legend=False)
    F.legend_outside(ax[0, 0])
    x = np.arange(len(d.runs))
    for a, values, ylabel, marker in (
        (ax[1, 0], [r.force_mae for r in d.runs], "force MAE (N)", "o-"),
        (ax[2, 0], [float(np.abs(r.joint_error).max()) for r in d.runs], "max |joint error| (m)", "s--"),
    ):
        a.semilogy(x, values, marker, color="k")
        a.set_xticks(x, [_setting_label(r) for r in d.runs], fontsize=8)
        F.label(a, None, ylabel, legend=False)
    ax[1, 0].set_title("as the constraints harden: time constant tc (s) and impedance d (-) of MuJoCo's "
                       "equalities", fontsize=9)
    F.label(ax[2, 0], "constraint setting, softest (MuJoCo's default) to hardest", None, legend=False)
    return F.finish(fig, out_dir / "mujoco_forward_softness.png")


def render(d: SoftnessStudy, out_dir: Path) -> Section:
    """The tables, figure, text and ``mujoco`` summary entry of :func:`softness_study`'s record."""
    path = _figure(out_dir, d)
    default, hardest = d.runs[0], d.runs[-1]
    mae_default = np.abs(default.force_error).mean(axis=0)
    rows = [(r.label, fmt(r.settings.timeconst), fmt(r.settings.dmax), fmt(r.step_s), fmt(r.force_mae, 3),
             fmt(np.abs(r.force_error).max(), 3), fmt(np.abs(r.joint_error).mean(), 3),
             fmt(np.abs(r.joint_error).max(), 3), fmt(r.closure_m, 3)) for r in d.runs]
    md = "\n".join([
        "## MuJoCo's forward simulation of the closed-form forces",
        "",
        ("MuJoCo, the third engine, built from the same URDF (`pps3_pin.engines.mujoco`), is driven open loop by "
         f"the closed-form forces of the paper trajectory (k_s = {fmt(d.stiffness / 1e3)} N/mm) with its RK4 and its "
         "soft equality constraints, the way a simulator user would run it. *Force error*: the closed-form force "
         "needed for MuJoCo's motion minus the force applied; *joint error*: MuJoCo's q_a minus the trajectory. "
         "This is a check of the simulator, not of the model, and not the paper's SOLIDWORKS comparison (that "
         "one compares the inverse dynamics of two different models); none of its numbers is set against the "
         "paper's MAE."),
        "",
        md_table(["joint", "force MAE at MuJoCo's defaults (N)"],
                 [(f"tau{i + 1}", fmt(mae_default[i], 3)) for i in range(3)]),
        md_table(["constraints", "tc (s)", "dmax (-)", "step (s)", "force MAE (N)", "force max (N)",
                  "joint MAE (m)", "joint max (m)", "closure opening (m)"], rows),
        F.markdown_image(path, "Top: force error at MuJoCo's default constraints. Middle and bottom: force MAE (N) "
                         "and largest joint error (m) for each constraint setting of the table, from MuJoCo's "
                         "default (softest) to the hardened one; each on its own axis and unit."),
        ("**What is softness and what is the model.** Every difference in the table is the simulator's "
         f"constraint softness. At MuJoCo's defaults the force MAE is {fmt(mae_default.mean(), 3)} N, with the "
         f"closures opening by up to {fmt(default.closure_m, 3)} m; it falls as the time constant and the impedance "
         f"harden the constraints, to {fmt(hardest.force_mae, 3)} N at the hardened setting, where MuJoCo's largest "
         "impedance (0.9999) sets the floor. None of it is a model difference: MuJoCo's inverse dynamics with hard "
         f"closures agrees with the closed form to {d.inverse_dynamics_diff:.1e} N on the trajectory (every 10th "
         "sample), i.e. to rounding (an implementation check)."),
        "",
    ])
    summary = {"mujoco": {
        "inverse_dynamics_max_diff_N": d.inverse_dynamics_diff,
        "default_force_mae_N": mae_default.tolist(),
        "study": [{"label": r.label, "timeconst_s": r.settings.timeconst, "dmax": r.settings.dmax, "step_s": r.step_s,
                   "force_mae_N": r.force_mae, "joint_max_m": float(np.abs(r.joint_error).max()),
                   "closure_m": r.closure_m} for r in d.runs],
        "seconds": d.seconds,
    }}
    return Section(md, summary, (path,))


def report_section(out_dir: Path, params: Params) -> Section:
    """The MuJoCo section (Markdown, summary entry ``"mujoco"``, one PNG); ~10 s."""
    return render(softness_study(params), out_dir)

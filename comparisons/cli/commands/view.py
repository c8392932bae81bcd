"""``pps3 view``: the mechanism as Pinocchio assembles it, in meshcat, with the closed-form platform as a wireframe."""

from __future__ import annotations

import argparse
import webbrowser
from pathlib import Path

import numpy as np

from closed_loop.io.atomic import is_stdio, write_text
from closed_loop.io.roles import input_argument, output_argument
from comparisons.cli import progress
from comparisons.cli.common import add_params_arguments, check_output, load_params, parse_floats
from comparisons.cli.csvio import read_all, stack, write_columns
from comparisons.cli.units import bounded
from pps3_pin.errors import InputError, WorkspaceError
from pps3_pin.mechanism import kinematics, workspace
from pps3_pin.mechanism.trajectory import paper_trajectory
from pps3_pin.mechanism.workspace import check_workspace


NAME = "view"
HELP = (
    "show a pose, a joint vector or a trajectory in meshcat: the mechanism as the Pinocchio model "
    "assembles it, with the closed-form platform as a magenta wireframe at true size; serves the viewer "
    "on 127.0.0.1 until Ctrl-C, or writes a self-contained HTML page with --html"
)
DERIVATIVE_COLUMNS = [f"{p}qa{i}" for p in ("d", "dd") for i in (1, 2, 3)]
RATE_RANGE_HZ = (0.0, 1000.0)
#: the most frames a scene holds (each is a Pinocchio assembly and a meshcat keyframe)
MAX_FRAMES = 20_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--pose", metavar="UX,UY,MZ", help="platform pose: tilt u_x, u_y (unitless) and height M_z (m)")
    src.add_argument("--joints", metavar="QA1,QA2,QA3", help="active joint positions, m (default: home, 0,0,0)")
    input_argument(
        src, "--trajectory", metavar="FILE.csv",
        help="animate a CSV with columns t (s), qa1..qa3 (m) (the output of `pps3 trajectory`); "
        "forces are shown when dqa1..dqa3 (m/s) and ddqa1..ddqa3 (m/s^2) are present too",
    )
    src.add_argument("--paper", action="store_true", help="animate the paper's validation trajectory (Eqs. 52-54)")
    add_params_arguments(parser)
    output_argument(parser, "--html", "-o", "--output", "--out", dest="html", metavar="FILE.html",
                        help="write the scene as a self-contained HTML page instead of serving it ('-' = standard output)")
    output_argument(parser, "--table", metavar="FILE.csv",
                        help="also write the values of every shown frame as CSV: t, qa1..3, dqa1..3, ddqa1..3 "
                        "(readable by inverse-dynamics and view --trajectory), then qp, tau, tau_closed_form, flexure, "
                        "sphere_force, ghost_offset")
    parser.add_argument("--force", action="store_true", help="overwrite --html / --table files if they exist")
    parser.add_argument("--rate", type=bounded(float, *RATE_RANGE_HZ, "Hz", lo_open=True), default=25.0,
                        metavar="HZ", help=f"animation frames per second of trajectory time, up to "
                        f"{RATE_RANGE_HZ[1]:g} (default 25); at most {MAX_FRAMES} frames")
    parser.add_argument("--open", action="store_true", help="open the viewer (or the HTML page) in the web browser")


def _single(qa, params, flag: str, text: str):
    try:
        check_workspace(qa, params, what="pose")
    except WorkspaceError as exc:
        raise exc.reworded(f"{flag} {text}: {exc.describe('pose')}") from None
    return qa


def _motion(args: argparse.Namespace, params):
    """(t, qa, dqa, ddqa, static, label) of what to show; dqa, ddqa None when unknown."""
    if args.paper:
        tr = paper_trajectory(params)
        workspace.check_workspace(tr.qa, params, what="trajectory sample")
        return tr.t, tr.qa, tr.dqa, tr.ddqa, False, "the paper's validation trajectory"
    if args.trajectory:
        cols, lines = read_all(args.trajectory, ["t", "qa1", "qa2", "qa3"], optional=DERIVATIVE_COLUMNS)
        t, qa = cols["t"], stack(cols, ["qa1", "qa2", "qa3"])
        bad = np.flatnonzero(np.diff(t) <= 0.0)
        if bad.size:
            raise InputError(f"'{args.trajectory}' line {lines[bad[0] + 1]}: t must increase (got {float(t[bad[0] + 1])!r} s)")
        try:
            workspace.check_workspace(qa, params, what="sample")
        except WorkspaceError as exc:
            raise exc.reworded(f"'{args.trajectory}' line {lines[exc.index]}: {exc}") from None
        if (float(t[-1]) - float(t[0])) * args.rate > MAX_FRAMES:
            raise InputError(f"'{args.trajectory}' spans {float(t[-1]) - float(t[0]):.6g} s: at --rate {args.rate:g} Hz "
                             f"that is more than {MAX_FRAMES} frames; use a lower --rate")
        if all(c in cols for c in DERIVATIVE_COLUMNS):
            d = stack(cols, DERIVATIVE_COLUMNS)
            return t, qa, d[:, :3], d[:, 3:], False, f"'{args.trajectory}'"
        return t, qa, None, None, False, f"'{args.trajectory}' (no dqa/ddqa columns: no forces)"
    if args.pose:
        text = args.pose
        qa = _single(kinematics.inverse(np.array(parse_floats(text, 3, "--pose")), params), params, "--pose", text)
    else:
        text = args.joints or "0,0,0"
        qa = _single(np.array(parse_floats(text, 3, "--joints")), params, "--joints", text)
    zero = np.zeros((1, 3))
    return np.zeros(1), qa[None, :], zero, zero, True, f"the pose qa = {', '.join(f'{x:.6g}' for x in qa)} m"


def _check_finite(columns: dict[str, np.ndarray], t: np.ndarray, label: str) -> None:
    """Refuse a scene whose values (positions, forces) are not all finite, naming the first column and time."""
    for name, values in columns.items():
        bad = ~np.isfinite(np.asarray(values, dtype=float))
        if bad.any():
            k = int(np.argmax(bad.reshape(len(t), -1).any(axis=1)))
            raise InputError(f"{label}: {name} is not finite at t = {float(t[k]):.6g} s; check the size and units of "
                             "the inputs and parameters (SI: m, m/s, m/s^2, kg, N/m)")



def run(args: argparse.Namespace) -> int:
    from closed_loop.viewer.scene import serve_until_interrupted
    from comparisons.viewer import scene as viewer
    from comparisons.viewer import view_states
    from pps3_pin.engines.pinocchio import PinocchioModel

    params = load_params(args)
    html = check_output(args.html, args.force, "--html", args) if args.html else None
    table = check_output(args.table, args.force, "--table", args) if args.table else None
    if html is not None and table is not None and not is_stdio(html) and html.resolve() == table.resolve():
        raise InputError("--html and --table name the same file")
    t, qa, dqa, ddqa, static, label = _motion(args, params)
    idx = view_states.frame_indices(t, args.rate)

    def pick(a):
        return None if a is None else a[idx]

    progress.stage(f"computing {len(idx)} frame(s) of {label}")
    model = PinocchioModel(params)
    states = view_states.compute_states(model, t[idx], qa[idx], pick(dqa), pick(ddqa), static=static)
    _check_finite(view_states.frame_columns(states), states.t, label)
    if table is not None:
        zero = np.zeros_like(states.qa)  # a static pose does not move: its rates are zero, not unknown
        rates = [(p, zero if r is None else r[idx]) for p, r in (("d", dqa), ("dd", ddqa)) if r is not None or static]
        joints = {f"{p}qa{i + 1}": a[:, i] for p, a in rates for i in range(3)}  # unknown rates: no columns
        frames = view_states.frame_columns(states)
        names = list(frames)
        at = names.index("qa3") + 1
        write_columns(table, {n: frames[n] for n in names[:at]} | joints | {n: frames[n] for n in names[at:]},
                      args.force)
    summary = view_states.summary(states)
    if html is not None:
        write_text(html, viewer.static_page(model, states, title=f"pps3 view: {label}"), args.force)
        if is_stdio(html):
            return 0
        print(f"wrote {html}: {label}, {len(states)} frame(s); open it in a web browser (no server needed)")
        print(summary)
        if args.open:
            webbrowser.open(Path(html).resolve().as_uri())
        return 0
    progress.stage(None)  # serving until Ctrl-C: nothing to repeat
    with viewer.LiveViewer() as live:
        viewer.populate(live.vis, model, states, repetitions=1000)
        print(f"meshcat viewer: {live.url}  ({label}, {len(states)} frame(s); serving on 127.0.0.1, Ctrl-C to stop)")
        print(summary, flush=True)
        if args.open:
            webbrowser.open(live.url)
        serve_until_interrupted(viewer.wait_until_interrupted)  # Ctrl-C or `kill` stops the server
    return 0

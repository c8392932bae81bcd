"""``closed-loop view``: any mechanism in meshcat, as closed_loop assembles it (:mod:`closed_loop.viewer.scene`).

One configuration (``--joints J=VALUE,...``, the others at the reference) or a trajectory (``--trajectory``:
a CSV with ``t`` and every ``q_J``, e.g. the output of ``closed-loop simulate``; ``tau_J`` columns of the
actuated joints, when all there, are shown too), resampled to ``--rate`` frames per second of trajectory time.
Written as a self-contained HTML page (``-o``) or served by a meshcat server on 127.0.0.1 until Ctrl-C.
"""

from __future__ import annotations

import math

NAME = "view"
HELP = ("show the mechanism in meshcat as closed_loop assembles it (its visual geometry, each closure's two "
        "frames and residual, optionally MuJoCo's assembly as a wireframe): a self-contained HTML page with -o, "
        "else a viewer on 127.0.0.1 until Ctrl-C")
RATE_RANGE_HZ = (0.0, 1000.0)
MAX_FRAMES = 20_000


def add_arguments(p) -> None:
    from closed_loop.io.roles import input_argument, output_argument

    src = p.add_mutually_exclusive_group()
    src.add_argument("--joints", metavar="J=VALUE,...",
                     help="independent coordinates to show (m or rad; names as in 'closed-loop info'), the others "
                          "at the reference configuration (the default)")
    input_argument(src, "--trajectory", metavar="FILE.csv",
                     help="animate a CSV with columns t (s) and q_J of every independent coordinate (e.g. the output "
                          "of 'closed-loop simulate'); tau_J of the actuated joints are shown when present")
    p.add_argument("--rate", type=float, default=25.0, metavar="HZ",
                   help=f"animation frames per second of trajectory time, up to {RATE_RANGE_HZ[1]:g} (default 25); "
                        f"at most {MAX_FRAMES} frames")
    output_argument(p, "-o", "--output", "--out", dest="output", metavar="FILE.html",
                   help="write a self-contained HTML page (opens with no network) instead of serving the viewer; "
                        "'-' writes it to standard output")
    p.add_argument("--ghost", choices=("mujoco",), help="also draw MuJoCo's assembly of each configuration as a "
                   "magenta wireframe")
    p.add_argument("--open", action="store_true", help="open the page (or the live viewer) in the web browser")


def _joints(text: str, mech):
    """Independent positions (ni_q,): the reference's, with the ``J=VALUE`` items of ``text`` replaced."""
    import numpy as np

    from closed_loop import ClosedLoopError

    qi = mech.independent_positions(mech.q_reference)
    names = list(mech.independent_q_names)
    given: dict[str, str] = {}
    for item in (x.strip() for x in text.split(",")):
        name, eq, value = item.partition("=")
        name = name.strip().removeprefix("q_")
        if not eq or name not in names:
            raise ClosedLoopError(f"--joints: {item!r} is not J=VALUE with J one of {', '.join(names)}")
        if name in given:
            raise ClosedLoopError(f"--joints: {name} is given twice ({given[name]!r} and {item!r}); give each "
                                  "coordinate once")
        given[name] = item
        try:
            x = float(value)
        except ValueError:
            x = math.nan
        if not math.isfinite(x):
            raise ClosedLoopError(f"--joints: {item!r}: the value must be a finite number (m or rad)")
        qi[names.index(name)] = x
    return np.array(qi)


def _trajectory(args, mech):
    """(t (n,), qi (n, ni_q), tau (n, na) or None) of ``--trajectory``."""
    import numpy as np

    from closed_loop import ClosedLoopError
    from closed_loop.io.csvstream import read_all

    qn = [f"q_{n}" for n in mech.independent_q_names]
    tn = [f"tau_{n}" for n in mech.independent_coordinates[: mech.split.na]]
    cols, lines = read_all(args.trajectory, ["t", *qn], optional=tn)
    t = cols["t"]
    shown = "standard input" if args.trajectory == "-" else f"'{args.trajectory}'"
    back = np.flatnonzero(~(np.diff(t) > 0.0))
    if back.size:
        i = int(back[0]) + 1
        raise ClosedLoopError(f"{shown} line {lines[i]}: t = {float(t[i])!r} s does not increase")
    if (float(t[-1]) - float(t[0])) * args.rate > MAX_FRAMES:
        raise ClosedLoopError(f"{shown} spans {float(t[-1]) - float(t[0]):.6g} s: at --rate {args.rate:g} Hz that is "
                              f"more than {MAX_FRAMES} frames; use a lower --rate")
    qi = np.stack([cols[n] for n in qn], axis=-1)
    tau = np.stack([cols[n] for n in tn], axis=-1) if tn and all(n in cols for n in tn) else None
    return t, qi, tau, lines



def run(args) -> int:
    import webbrowser
    from pathlib import Path

    import numpy as np

    import closed_loop
    from closed_loop import ClosedLoopError
    from closed_loop.cli.commands import load, stage
    from closed_loop.io.atomic import check_output, is_stdio, write_text
    from closed_loop.viewer import frames as view_frames
    from closed_loop.viewer import scene
    from closed_loop.viewer.geometry import model_pieces

    if not (math.isfinite(args.rate) and RATE_RANGE_HZ[0] < args.rate <= RATE_RANGE_HZ[1]):
        raise ClosedLoopError(f"--rate must be above {RATE_RANGE_HZ[0]:g} and at most {RATE_RANGE_HZ[1]:g} Hz, "
                              f"got {args.rate!r}")
    html = check_output(args.output, args.force) if args.output else None
    mech = load(args)
    tell = getattr(args, "tell", lambda text: None)
    label = Path(args.model).name
    if args.trajectory:
        t, qi, tau, lines = _trajectory(args, mech)
        idx = view_frames.frame_indices(t, args.rate)
        t, qi, lines = t[idx], qi[idx], lines[idx]
        tau = None if tau is None else tau[idx]
        what = f"'{args.trajectory}', {len(t)} frame(s)"
    else:
        qi = _joints(args.joints, mech) if args.joints else mech.independent_positions(mech.q_reference)
        qi, tau, lines, t = qi[None], None, None, np.zeros(1)
        what = "one configuration"
    stage(args, f"assembling {what}")
    try:
        frames = view_frames.compute_frames(mech, t, qi, tau, ghost=args.ghost == "mujoco", label=label)
    except closed_loop.AssemblyError as exc:
        text = str(exc).split(": ", 1)[-1] if str(exc).startswith("sample ") else str(exc)
        if lines is None:
            raise ClosedLoopError(f"--joints {args.joints or '(the reference)'}: {text}") from None
        if not 0 <= exc.index < len(lines):
            raise
        raise ClosedLoopError(f"'{args.trajectory}' line {lines[exc.index]}: {text}") from None
    pieces, notices = model_pieces(mech, args.model)
    for notice in notices:
        tell(f"notice: {notice}")
    if html is not None:
        write_text(html, scene.static_page(mech, pieces, frames, title=f"closed-loop view: {label}"), args.force)
        if is_stdio(html):
            return 0
        print(f"wrote {html}: {label}, {what}; open it in a web browser (no server needed)")
        print(frames.texts[0])
        if args.open:
            webbrowser.open(Path(html).resolve().as_uri())
        return 0
    stage(args, None)  # serving until Ctrl-C: nothing to repeat
    with scene.LiveViewer() as live:
        scene.populate(live.vis, mech, pieces, frames, repetitions=1000)
        print(f"meshcat viewer: {live.url}  ({label}, {what}; serving on 127.0.0.1, Ctrl-C to stop)", flush=True)
        print(frames.texts[0], flush=True)
        if args.open:
            webbrowser.open(live.url)
        scene.serve_until_interrupted()
    return 0

r"""The sub-commands of ``closed-loop``: ``info``, ``inverse-dynamics``, ``forward-dynamics``.

Coordinates are named by joint (:mod:`closed_loop.coordinates`): a 1-dof joint ``J`` gives the
columns ``q_J`` (m or rad), ``dq_J`` (m/s or rad/s), ``ddq_J`` (m/s^2 or rad/s^2), ``tau_J``
(N or N m); a joint with several coordinates gives ``J_0``, ``J_1``, ... (a free flyer:
position x y z and quaternion x y z w, then velocities in its own frame, Pinocchio's convention).

The two dynamics commands solve, for every row, the equations of motion of
:class:`closed_loop.ClosedLoopMechanism` in independent coordinates :math:`q_i`:

* ``inverse-dynamics``: :math:`\tau_i = G^T (M a + h - \tau_s - \tau_d)` with the motion completed from
  :math:`(q_i, \dot q_i, \ddot q_i)` (tangent-space projection, :mod:`closed_loop.dynamics`);
* ``forward-dynamics``: :math:`\ddot q_i` under the actuator forces :math:`\tau_a` (zero on the others).

Files go through :mod:`closed_loop.io`: the input is read in chunks (rows in input order, extra columns
ignored, a ``t`` column (s) carried through, ``-`` = standard input), the output is written to a
temporary file renamed into place at the end (``-`` = standard output; an existing file only with
``--force``, checked before any work and again at the rename).
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Callable, Sequence

import numpy as np

import closed_loop
from closed_loop.io import CliIOError
from closed_loop.io.atomic import check_input, check_output, open_output, write_text
from closed_loop.io.cli import Fraction
from closed_loop.io.csvstream import CsvReader, CsvWriter

_SAMPLE = re.compile(r"^sample (\d+): ")


def load(args) -> closed_loop.ClosedLoopMechanism:
    """The mechanism of MODEL (and ``--loops``); a missing file, a folder or a FIFO is named as such."""
    for flag, path in (("model", args.model), ("--loops", args.loops)):
        if path is not None:
            check_input(path, flag)
    stage(args, f"loading the model '{args.model}'")
    mech = closed_loop.load_path(args.model, args.loops)
    tell = getattr(args, "tell", None) or (lambda text: sys.stderr.write(f"closed-loop: {text}\n"))
    for notice in getattr(mech, "notices", ()):  # what the loader left out as MuJoCo does, one line each
        tell(f"notice: {notice}")
    return mech


def stage(args, text: str | None) -> None:
    """Say what the command now does: a heartbeat line repeats it while nothing else is printed for 5 s
    (:class:`closed_loop.io.cli.Heartbeat`)."""
    getattr(args, "stage", lambda text: None)(text)


def read_files(args) -> list[tuple[str, str | None]]:
    """The (flag, path) pairs of the files the command reads: an output may be none of them."""
    loops = args.loops
    if loops is None and str(args.model).endswith(".urdf"):
        loops = str(args.model)[: -len(".urdf")] + ".loops.toml"  # the sidecar the loader reads beside it
    return [("model", args.model), ("--loops", loops), ("--input", getattr(args, "input", None))]


def info(args) -> int:
    """Print the structure of the mechanism; with ``--json FILE``, write it as JSON (``-``: only the JSON, on stdout)."""
    if args.json is not None:
        check_output(args.json, args.force, "--json", read_files(args))
    mech = load(args)
    d = mech.describe()
    d["columns"] = {name: {"input": inputs, "output": outputs} for name, (inputs, outputs) in table_columns(mech).items()}
    d["reference"] = dict(zip(columns("q", mech.independent_q_names),
                              mech.independent_positions(mech.q_reference).tolist()))
    text = json.dumps(d, indent=2) + "\n"
    if args.json == "-":
        write_text("-", text)
        return 0
    lines = [
        f"model: {args.model}",
        f"joints ({len(d['joints'])}): {', '.join(d['joints'])}",
        f"actuated ({len(d['actuated'])}): {', '.join(d['actuated']) or '-'}",
        f"independent coordinates ({len(d['independent'])}): {', '.join(d['independent'])}",
        f"free joints ({len(d['free'])}): {', '.join(d['free']) or '-'}",
        (f"closures: {len(d['closures'])}{_couplings(d)}, {d['closure_rows']} rows, rank {d['rank']}, "
         f"{d['redundant_rows']} redundant rows dropped"),
        *(_closure_line(c) for c in d["closures"]),
        f"residual at the assembled reference: {d['residual_at_reference']:.3g} m or rad",
        "gravity: (" + ", ".join(f"{g:g}" for g in d["gravity"]) + ") m/s^2",
        f"springs ({len(d['springs'])}): " + (", ".join(
            f"{s['joint']} {s['stiffness']:g} {_unit(mech, s['joint'], 'N/m', 'N m/rad')} "
            f"(rest {s['rest']:g} {_unit(mech, s['joint'], 'm', 'rad')})" for s in d["springs"]) or "-"),
        f"dampers ({len(d['damping'])}): " + (", ".join(
            f"{j} {c:g} {_unit(mech, j, 'N s/m', 'N m s/rad')}" for j, c in d["damping"].items()) or "-"),
        *(f"{name}: columns {', '.join(c['input'])} -> {', '.join(c['output'])}" for name, c in d["columns"].items()),
        "independent positions at the reference: " + ", ".join(f"{k}={v:.6g}" for k, v in d["reference"].items()),
    ]
    if args.json is not None:
        write_text(args.json, text, args.force, "--json")
    write_text("-", "\n".join(lines) + "\n")
    return 0


def _closure_line(c: dict) -> str:
    """One closure of ``info``: its type and frames, or a coupling's name and polynomial."""
    if c["type"] == "coupling":  # (L_b - L_b0) = p(L_a - L_a0), m or rad
        def side(length, ref):
            terms = [("" if k == 1.0 else f"{abs(k):g} ") + j for j, k in length]
            text = terms[0] if length[0][1] >= 0 or length[0][1] == 1.0 else f"-{terms[0]}"
            for (_, k), term in zip(length[1:], terms[1:]):
                text += f" {'-' if k < 0 else '+'} {term}"
            return text + (f" {'-' if ref > 0 else '+'} {abs(ref):g}" if ref else "")
        poly = " ".join(f"{x:g}" for x in c["polycoef"])
        follower = side(c["follower"], c["follower_ref"])
        leader = f"p({side(c['leader'], c['leader_ref'])})" if c["leader"] else "c0"
        return f"  coupling {c['name']}: {follower} = {leader}, polycoef {poly}"
    return f"  {c['type']} {c['frame_a']} - {c['frame_b']}"


def _couplings(d: dict) -> str:
    """`` (K couplings)`` when some closures are joint-space couplings (gears, mimic joints, tendon equalities)."""
    k = sum(c["type"] == "coupling" for c in d["closures"])
    return f" ({k} coupling{'s' * (k != 1)})" if k else ""


def _unit(mech, joint: str, prismatic: str, revolute: str) -> str:
    """``prismatic`` for a prismatic joint of ``mech``, else ``revolute`` (springs and dampers sit on 1-dof joints)."""
    kind = mech.physics.model.joints[mech.physics.model.getJointId(joint)].shortname()
    return prismatic if "Prismatic" in kind or kind[-2:] in ("PX", "PY", "PZ") else revolute


def columns(prefix: str, names: Sequence[str]) -> list[str]:
    """``prefix_J`` for every coordinate name ``J``."""
    return [f"{prefix}_{n}" for n in names]


def _at_line(exc: closed_loop.AssemblyError, shown: str, lines: np.ndarray) -> closed_loop.ClosedLoopError:
    """The error of sample ``exc.index`` of a chunk, its "sample k: " replaced by the file and line of that row."""
    if not 0 <= exc.index < len(lines):
        return exc
    return closed_loop.ClosedLoopError(f"'{shown}' line {lines[exc.index]}: {_SAMPLE.sub('', str(exc))}")


_MISSING = re.compile(r"missing column '([^']*)'")


def _open(path: str, inputs: Sequence[str], mech) -> CsvReader:
    """The reader of ``inputs``; a missing column of an unactuated coordinate says why it is needed."""
    try:
        return CsvReader(path, inputs, optional=["t"])
    except CliIOError as exc:
        match = _MISSING.search(str(exc))
        column = "" if match is None else match.group(1)
        coordinate = column.split("_", 1)[-1]
        if match is None or column.startswith("tau_") or coordinate in mech.actuated_joints:
            raise
        joint = coordinate if coordinate in mech.independent_joints else coordinate.rsplit("_", 1)[0]
        hint = (f"{match.group(0)} (joint {joint} is an unactuated independent coordinate: "
                "the closures leave it free, so its motion is an input)")
        raise CliIOError(str(exc).replace(match.group(0), hint)) from None


def _stream(args, mech, inputs: Sequence[str], outputs: Sequence[str],
            compute: Callable[[np.ndarray], np.ndarray]) -> int:
    """Read ``inputs`` (and ``t``) chunk by chunk, write ``t`` and ``outputs`` = ``compute(chunk)`` row for row."""
    with _open(args.input, inputs, mech) as reader, open_output(args.output, args.force) as fh:
        stdin = reader.shown == "standard input"
        bar = Fraction(getattr(args, "tell", lambda text: None), f"{args.command.replace('-', ' ')} of "
                       f"{reader.shown if stdin else repr(reader.shown)}", 0 if stdin else os.path.getsize(args.input))
        has_t = "t" in reader.columns
        writer = None  # the header waits for the first computed chunk: a bad first chunk leaves stdout empty
        stage(args, f"{args.command.replace('-', ' ')} of {reader.shown if stdin else repr(reader.shown)}")
        n = len(inputs)
        for chunk in reader:
            if not len(chunk.lines):
                continue
            try:
                out = compute(chunk.data[:, :n])
            except closed_loop.AssemblyError as exc:
                raise _at_line(exc, reader.shown, chunk.lines) from None
            bad = ~np.isfinite(out).all(axis=1)
            if bad.any():
                raise closed_loop.ClosedLoopError(
                    f"'{reader.shown}' line {chunk.lines[int(np.argmax(bad))]}: the result is not finite; "
                    "check the size and units of the inputs (SI: m or rad, per s, per s^2, N or N m)")
            if writer is None:
                writer = CsvWriter(fh, (["t"] if has_t else []) + list(outputs))
            writer.write(np.concatenate([chunk.data[:, n:], out], axis=1) if has_t else out)
            if not stdin:
                bar.at(reader.chars)
        if reader.rows == 0:
            raise closed_loop.ClosedLoopError(f"'{reader.shown}' has a header but no data rows")
    return 0


def table_columns(mech) -> dict[str, tuple[list[str], list[str]]]:
    """{command: (input columns, output columns)} of the two dynamics commands (``t`` optional, not listed)."""
    state = columns("q", mech.independent_q_names) + columns("dq", mech.independent_coordinates)
    actuated = list(mech.independent_coordinates[: mech.split.na])  # the actuated velocities come first
    return {
        "inverse-dynamics": (state + columns("ddq", mech.independent_coordinates),
                             columns("tau", mech.independent_coordinates)),
        "forward-dynamics": (state + columns("tau", actuated), columns("ddq", mech.independent_coordinates)),
    }


def _dynamics(args, table: str, compute) -> int:
    """Stream the rows of ``table`` ("inverse-dynamics" or "forward-dynamics"): ``compute(mech, q, dq, x)``
    gets the independent positions (n, ni_q), velocities (n, ni) and the third input block of each chunk."""
    check_output(args.output, args.force, inputs=read_files(args))
    mech = load(args)
    nq, ni = len(mech.independent_q_names), mech.split.ni
    inputs, outputs = table_columns(mech)[table]
    return _stream(args, mech, inputs, outputs,
                   lambda x: compute(mech, x[:, :nq], x[:, nq : nq + ni], x[:, nq + ni :]))


def inverse_dynamics(args) -> int:
    """tau_J (N or N m) for every independent coordinate from q_J, dq_J, ddq_J."""
    return _dynamics(args, "inverse-dynamics",
                     lambda mech, q, dq, ddq: mech.inverse_dynamics_independent(q, dq, ddq, method="tangent")[0])


def forward_dynamics(args) -> int:
    """ddq_J for every independent coordinate from q_J, dq_J and tau_J (N or N m) of every actuated coordinate."""
    return _dynamics(args, "forward-dynamics",
                     lambda mech, q, dq, tau: mech.forward_dynamics_independent(q, dq, tau)[0][:, mech.split.ind_v])

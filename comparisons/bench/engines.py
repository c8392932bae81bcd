r"""The bench's engine rows (``pps3 bench``): the compiled closed form, its C export, MuJoCo, start-up; one run.

:func:`engine_results` adds to :func:`comparisons.bench.timings.run_bench`'s measurements:

- ``kernel_backend``: the closed-form kernel's back end in this run and why
  (:func:`pps3_pin.closed_form.backends.backend_status`: the C extension, or numpy);
- ``compiled``: rows of :func:`comparisons.bench.compiled.compiled_rows` (single calls, the float
  entry, batches on one thread, the batches of 1e5 split over the kernel's threads in wall time, which
  the batch targets compare, the 4 s simulation with its RK4 loop in C, the numpy back end beside them); the
  single calls and batches through :mod:`pps3_pin.closed_form.dynamics` are the bench's own
  closed-form figures (that path *is* the compiled one where the extension is built), not measured twice;
- ``c_export``: rows of :func:`comparisons.bench.compiled.c_export_rows` (none without a C compiler);
- ``mujoco``: MuJoCo's per-call costs on the same mechanism (:func:`pps3_pin.engines.mujoco.mujoco_costs`,
  µs: ``mj_forward`` with the three closures, ``mj_inverse``, one RK4 ``mj_step``, ...);
- ``mujoco_ratios``: MuJoCo's cost over the closed form's, both measured in this process,
  :math:`r = t_{MuJoCo} / t_{closed\,form}` (> 1: the closed form is faster). Forward dynamics:
  ``mj_forward`` over one call of :func:`pps3_pin.closed_form.dynamics.forward_dynamics` on (3,) arrays,
  over the float entry :func:`pps3_pin.codegen.compiled.scalar_forward_dynamics`, and over the closed
  form's per-sample time in a batch of 4001; inverse dynamics likewise with ``mj_inverse``;
  simulation: 4000 RK4 ``mj_step`` (the paper's 4 s at 1 ms) over the closed form's 4 s simulation;
- ``first_call`` and ``startup``: rows of :mod:`comparisons.bench.startup` (fresh processes: the
  first-call costs the warm figures leave out, and whole-command times);
- ``compiled_targets``: the compiled path's speed targets (:data:`TARGETS_COMPILED`) beside the measurements.

A measurement that could not be made (the extension or MuJoCo missing) is ``None`` and its target is not met.
"""

from __future__ import annotations

from typing import Any

from pps3_pin.closed_form import backends
from pps3_pin.codegen import compiled
from pps3_pin.mechanism.params import Params

from comparisons.bench.compiled import BATCHES, c_export_rows, compiled_rows
from comparisons.bench.startup import first_call_rows, startup_rows

#: (key, description, unit, comparison, target) of the compiled path, measured by :func:`engine_results`
TARGETS_COMPILED = (
    ("id_single_us", "inverse dynamics, one call, dynamics.inverse_dynamics((3,) arrays)", "us", "<=", 0.4),
    ("fd_single_us", "forward dynamics, one call, dynamics.forward_dynamics((3,) arrays)", "us", "<=", 0.4),
    ("mj_inverse_over_id_single", "mj_inverse / closed-form inverse dynamics, (3,) arrays", "x", ">=", 10.0),
    ("mj_forward_over_fd_single", "mj_forward / closed-form forward dynamics, (3,) arrays", "x", ">=", 10.0),
    ("id_batch_100000_us", "inverse dynamics, batch N=100000 on the kernel's threads, wall time", "us/sample", "<=", 0.02),
    ("fd_batch_100000_us", "forward dynamics, batch N=100000 on the kernel's threads, wall time", "us/sample", "<=", 0.02),
    ("simulation_4s_s", "closed-form simulation of the paper's 4 s at 1 ms (RK4), in process", "s", "<=", 0.01),
    ("inverse_dynamics_over_params", "pps3 inverse-dynamics (4001 rows) / pps3 params, whole process", "x", "<=", 1.3),
    ("pps3_help_s", "pps3 --help, whole process", "s", "<=", 0.3),
    ("closed_loop_help_s", "closed-loop --help, whole process", "s", "<=", 0.3),
)
#: the paper simulation's step count at 1 ms (4 s)
PAPER_STEPS = 4000


def _mujoco_costs(p: Params, samples: int, repeat: int) -> dict[str, float]:
    try:
        from pps3_pin.engines.mujoco import mujoco_costs
    except ImportError:
        return {}
    return mujoco_costs(p, samples=samples, repeat=repeat)


def _ratio(num: float | None, den: float | None) -> float | None:
    return None if num is None or den is None or den <= 0.0 else num / den


def engine_results(p: Params, closed_form: dict[str, Any], pinocchio: dict[str, Any], repeats: int, min_time: float,
                   quick: bool = False, say=lambda msg: None) -> dict[str, Any]:
    """The compiled, C-export, MuJoCo and start-up measurements, their ratios and the compiled path's targets
    (module docstring).

    ``closed_form`` / ``pinocchio`` are :func:`~comparisons.bench.timings.run_bench`'s sections, measured
    in the same process; ``quick`` measures MuJoCo on fewer samples and each command once."""
    cf = closed_form
    batch = cf["inverse_dynamics_batch_us_per_sample"]
    say("compiled closed form")
    known = {"id_single_us": cf["inverse_dynamics_single_us"], "fd_single_us": cf["forward_dynamics_single_us"],
             **{f"id_batch_{n}": batch[str(n)] for n in BATCHES}}  # the default path is the compiled one
    comp = compiled_rows(p, repeats, min_time, known if compiled.available() else None)
    say("exported C")
    c_rows = c_export_rows(p)
    say("MuJoCo per-call costs")
    mj = _mujoco_costs(p, 10 if quick else 50, repeats)
    say("first calls and command start-up (fresh processes)")
    first = first_call_rows(1 if quick else 3)
    start = startup_rows(1 if quick else 5)
    have = {r["key"]: r["value"] for r in comp + start}
    sim_s = have.get("compiled_simulation_4s_s", cf["simulation"]["seconds_per_4s"])
    fwd, inv, step = mj.get("mj_forward_us"), mj.get("mj_inverse_us"), mj.get("mj_step_rk4_us")
    ratios = {
        "mj_forward_over_closed_form_forward_single": _ratio(fwd, cf["forward_dynamics_single_us"]),
        "mj_forward_over_closed_form_forward_float": _ratio(fwd, have.get("compiled_fd_float_us")),
        "mj_forward_over_closed_form_forward_batch_4001": _ratio(fwd, cf["forward_dynamics_batch_4001_us_per_sample"]),
        "mj_inverse_over_closed_form_inverse_single": _ratio(inv, cf["inverse_dynamics_single_us"]),
        "mj_inverse_over_closed_form_inverse_batch_4001": _ratio(inv, batch["4001"]),
        "mj_step_over_closed_form_rk4_step": _ratio(step, cf["rk4_step_us"]),
        "mj_step_4000_over_closed_form_simulation_4s": _ratio(None if step is None else step * PAPER_STEPS * 1e-6,
                                                              sim_s),
    }
    measured = {
        "id_single_us": cf["inverse_dynamics_single_us"],
        "fd_single_us": cf["forward_dynamics_single_us"],
        "mj_inverse_over_id_single": ratios["mj_inverse_over_closed_form_inverse_single"],
        "mj_forward_over_fd_single": ratios["mj_forward_over_closed_form_forward_single"],
        "id_batch_100000_us": have.get("compiled_id_batch_100000_threaded_us_per_sample"),
        "fd_batch_100000_us": have.get("compiled_fd_batch_100000_threaded_us_per_sample"),
        "simulation_4s_s": sim_s,
        **{key: have[key] for key in ("inverse_dynamics_over_params", "pps3_help_s", "closed_loop_help_s")},
    }
    return {"kernel_backend": backends.backend_status(), "compiled": comp, "c_export": c_rows, "mujoco": mj,
            "mujoco_ratios": ratios, "first_call": first, "startup": start,
            "compiled_targets": check_targets(TARGETS_COMPILED, measured)}


def check_targets(targets, measured: dict[str, float | None]) -> list[dict[str, Any]]:
    """``[{name, description, unit, measured, target, met}]`` for ``targets`` rows (key, description, unit,
    comparison ``<=`` / ``>=`` / ``<``, value); a measurement of ``None`` does not meet its target."""
    out = []
    for key, what, unit, op, value in targets:
        m = measured[key]
        met = m is not None and (m <= value if op == "<=" else m >= value if op == ">=" else m < value)
        out.append({"name": key, "description": what, "unit": unit, "measured": m, "target": f"{op} {value:g}",
                    "met": bool(met)})
    return out


def _num(x: float | None, width: int, spec: str = ".4g") -> str:
    return f"{'-' if x is None else format(x, spec):>{width}}"


def format_targets(targets: list[dict[str, Any]], title: str = "target") -> list[str]:
    """A plain-text table of :func:`check_targets` rows."""
    lines = [f"{title:<80}{'measured':>12}{'target':>10}  met"]
    for t in targets:
        lines.append(f"{t['description'] + ' (' + t['unit'] + ')':<80}{_num(t['measured'], 12)}{t['target']:>10}  "
                     f"{'yes' if t['met'] else 'NO'}")
    return lines


def format_engines(results: dict[str, Any]) -> list[str]:
    """The engine rows of ``results`` (:func:`engine_results` merged into the bench results) as text lines."""
    from comparisons.bench.compiled import format_rows

    lines = ["compiled closed form (C extension) and the numpy back end, same process, warm:",
             format_rows(results["compiled"])]
    if results["c_export"]:
        lines += ["", "exported C (pps3 export-c), small driver:", format_rows(results["c_export"])]
    else:
        lines += ["", "exported C: no C compiler (cc) found, not measured"]
    mj = results["mujoco"]
    lines.append("")
    if mj:
        lines += ["MuJoCo on the same mechanism (mujoco_costs; inverse/forward_dynamics: per sample of a batch):"]
        lines += [f"  {k[:-3] + ' (' + k[-2:] + ')':<56}{v:>12.4g}" for k, v in mj.items()]
        lines += ["MuJoCo / closed form, same process (x; > 1: the closed form is faster):"]
        lines += [f"  {k:<56}{_num(v, 12, '.3g')}" for k, v in results["mujoco_ratios"].items()]
    else:
        lines.append("MuJoCo: not installed, not measured")
    lines += ["", "first calls in a fresh process (left out of the warm figures above):", format_rows(results["first_call"])]
    lines += ["", "whole processes (medians):", format_rows(results["startup"])]
    return [*lines, "", *format_targets(results["compiled_targets"], "compiled-path target")]

r"""Timings of the three engines on this machine (``pps3 bench``): medians of repeats after a warm-up.

Measured in one run:

- closed-form inverse dynamics (:func:`pps3_pin.closed_form.dynamics.inverse_dynamics`, compiled where the C
  extension is built) per sample in batches of N = 4001, 10000 and 100000, and for one sample called from
  Python ((3,) arrays); forward dynamics per sample in a batch of 4001;
- Pinocchio closed-loop inverse dynamics (:class:`pps3_pin.engines.pinocchio.PinocchioModel`)
  per sample over a batch of the paper trajectory's samples;
- forward dynamics: one call of each model's ``forward_dynamics`` for one sample, and one
  RK4 step of each simulator (:mod:`pps3_pin.engines.simulation`: four evaluations; Pinocchio
  re-assembles warm-started from the previous stage);
- the paper trajectory's 4 s at 1 ms simulated open loop under its feed-forward forces;
- the ratios between them, and the closed-form batch time and peak traced memory
  (``tracemalloc``) for N = 1 .. 1e6, with the log-log slope of time over N (1 = linear);
- the compiled path's rows, the exported C's per-call times, MuJoCo's per-call costs on the
  same mechanism, their ratios and the compiled path's targets (:mod:`comparisons.bench.engines`).

Every timing: one warm-up call, then ``repeats`` runs of ``number`` calls (``number``
chosen so that a run lasts about ``min_time``), the median of the per-call times, in CPU
time of the process on one thread (the compiled kernel's batches are measured with one thread here;
:mod:`comparisons.bench.compiled` adds them split over threads, in wall time) (:data:`comparisons.bench.measure.clock`: the wall time on an idle
machine, and not inflated by other processes on a shared one); the load average at the
start is recorded beside.
:data:`TARGETS` are the project's goals on its 2-core machine; tests check the fields,
never the values.
"""

from __future__ import annotations

import os
import platform
import statistics
from dataclasses import dataclass
from typing import Any

import numpy as np

from pps3_pin.closed_form import dynamics
from pps3_pin.codegen import compiled
from pps3_pin.mechanism.params import Params, resolve
from pps3_pin.engines.registry import get_model
from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, simulate
from pps3_pin.mechanism.trajectory import paper_trajectory

from comparisons.bench.engines import check_targets, engine_results, format_engines, format_targets
from comparisons.bench.measure import CLOCK_NAME, clock, median_time, peak_memory, tiled

#: (key, description, unit, comparison, target value)
TARGETS = (
    ("cf_batch_us_per_sample", "closed-form inverse dynamics, batch N=100000", "us/sample", "<=", 0.5),
    ("cf_single_us", "closed-form inverse dynamics, one sample from Python", "us", "<=", 20.0),
    ("pin_us_per_sample", "Pinocchio closed-loop inverse dynamics", "us/sample", "<=", 20.0),
    ("speedup_batch_vs_pinocchio", "closed-form batch speed-up over Pinocchio, per sample", "x", ">=", 30.0),
    ("cf_simulation_4s_s", "closed-form simulation of 4 s at 1 ms (RK4)", "s", "<", 0.5),
)


@dataclass(frozen=True)
class Settings:
    """Sizes and repeats of one benchmark run."""

    quick: bool = False
    repeats: int = 7
    min_time: float = 0.2  #: s per repeat
    pin_samples: int = 1000
    sim_duration: float = 4.0  #: s of simulated time (the paper trajectory)
    sim_repeats: int = 3
    scaling: tuple[int, ...] = (1, 10, 100, 1000, 10_000, 100_000, 1_000_000)

    @classmethod
    def for_mode(cls, quick: bool) -> "Settings":
        if not quick:
            return cls()
        return cls(True, 3, 0.01, 50, 0.05, 1, (1, 10, 100, 1000, 10_000))


def run_bench(settings: Settings = Settings(), params: Params | None = None, progress=None) -> dict[str, Any]:
    """All measurements as a JSON-ready dictionary (see the module docstring). ``progress(msg)`` is told each step."""
    p = resolve(params)
    machine = _machine()  # the load average before the run
    say = progress or (lambda msg: None)
    reps, tmin = settings.repeats, settings.min_time
    tr = paper_trajectory(p)
    qa, dqa, ddqa = tr.qa, tr.dqa, tr.ddqa
    tau_tr = dynamics.inverse_dynamics(qa, dqa, ddqa, p)
    cf, pm = {}, {}

    say("closed-form inverse dynamics")
    batch = {}
    for n in (4001, 10_000, 100_000):
        x = [tiled(a, n) for a in (qa, dqa, ddqa)]
        with compiled.using_threads(1):  # CPU time of one thread: the threaded batches are compiled rows
            batch[str(n)] = median_time(lambda: dynamics.inverse_dynamics(*x, p), reps, tmin) / n * 1e6
    cf["inverse_dynamics_batch_us_per_sample"] = batch
    q1, v1, a1 = qa[1234].copy(), dqa[1234].copy(), ddqa[1234].copy()
    cf["inverse_dynamics_single_us"] = median_time(lambda: dynamics.inverse_dynamics(q1, v1, a1, p), reps, tmin) * 1e6
    t1 = tau_tr[1234].copy()
    cf["forward_dynamics_single_us"] = median_time(lambda: dynamics.forward_dynamics(q1, v1, t1, p), reps, tmin) * 1e6
    fx = [tiled(a, 4001) for a in (qa, dqa, tau_tr)]
    cf["forward_dynamics_batch_4001_us_per_sample"] = (
        median_time(lambda: dynamics.forward_dynamics(*fx, p), reps, tmin) / 4001 * 1e6
    )

    say("Pinocchio inverse dynamics")
    model = get_model("pinocchio", p)
    k = settings.pin_samples
    sl = slice(0, k)
    pm["inverse_dynamics_us_per_sample"] = (
        median_time(lambda: model.inverse_dynamics(qa[sl], dqa[sl], ddqa[sl]), max(3, reps // 2), tmin) / k * 1e6
    )
    pm["samples"] = k
    pm["forward_dynamics_single_us"] = median_time(lambda: model.forward_dynamics(q1, v1, t1), reps, tmin) * 1e6

    say("RK4 steps and simulations")
    forces = PiecewiseLinear(tr.t, tau_tr)
    x0 = np.concatenate([qa[0], dqa[0]])
    n_sim = int(round(settings.sim_duration / 1e-3))
    for out, sim in ((cf, Simulator(get_model("closed-form", p))), (pm, Simulator(model))):
        out["rk4_step_us"] = median_time(lambda: sim.step(0.0, x0, 1e-3, forces), reps, tmin) * 1e6
        simulate(sim, qa[0], dqa[0], forces, 0.0, 2e-3, 1e-3)  # warm-up: a compiled loop loads on first use
        times = []
        for _ in range(settings.sim_repeats):
            t0 = clock()
            simulate(sim, qa[0], dqa[0], forces, 0.0, n_sim * 1e-3, 1e-3)
            times.append(clock() - t0)
        seconds = statistics.median(times)
        out["simulation"] = {"duration_s": n_sim * 1e-3, "step_s": 1e-3, "steps": n_sim, "seconds": seconds,
                             "seconds_per_4s": seconds * 4.0 / (n_sim * 1e-3)}

    say("batch scaling")
    scaling = {"n": [], "seconds": [], "us_per_sample": [], "peak_bytes": []}
    for n in settings.scaling:
        x = [tiled(a, n) for a in (qa, dqa, ddqa)]
        with compiled.using_threads(1):
            s = median_time(lambda: dynamics.inverse_dynamics(*x, p), max(3, reps // 2), tmin)
        scaling["n"].append(n)
        scaling["seconds"].append(s)
        scaling["us_per_sample"].append(s / n * 1e6)
        scaling["peak_bytes"].append(peak_memory(lambda: dynamics.inverse_dynamics(*x, p)))
    big = [i for i, n in enumerate(scaling["n"]) if n >= scaling["n"][-1] // 100]
    logn = np.log([scaling["n"][i] for i in big])
    scaling["loglog_slope_large_n"] = float(np.polyfit(logn, np.log([scaling["seconds"][i] for i in big]), 1)[0])
    nmax = scaling["n"][-1]
    scaling["output_bytes_largest_n"] = nmax * 3 * 8
    scaling["peak_bytes_per_sample_largest_n"] = scaling["peak_bytes"][-1] / nmax

    pin_us = pm["inverse_dynamics_us_per_sample"]
    ratios = {
        "inverse_dynamics_pinocchio_over_closed_form_batch": pin_us / batch["100000"],
        "inverse_dynamics_pinocchio_over_closed_form_single": pin_us / cf["inverse_dynamics_single_us"],
        "closed_form_single_over_batch": cf["inverse_dynamics_single_us"] / batch["100000"],
        "forward_dynamics_pinocchio_over_closed_form": pm["forward_dynamics_single_us"]
        / cf["forward_dynamics_single_us"],
        "rk4_step_pinocchio_over_closed_form": pm["rk4_step_us"] / cf["rk4_step_us"],
        "simulation_pinocchio_over_closed_form": pm["simulation"]["seconds"] / cf["simulation"]["seconds"],
    }
    measured = {
        "cf_batch_us_per_sample": batch["100000"],
        "cf_single_us": cf["inverse_dynamics_single_us"],
        "pin_us_per_sample": pin_us,
        "speedup_batch_vs_pinocchio": ratios["inverse_dynamics_pinocchio_over_closed_form_batch"],
        "cf_simulation_4s_s": cf["simulation"]["seconds_per_4s"],
    }

    engines = engine_results(p, cf, pm, reps, tmin, settings.quick, say)
    return {
        "machine": machine,
        "settings": {"quick": settings.quick, "repeats": reps, "min_time_s": tmin, "sim_repeats": settings.sim_repeats,
                     "clock": CLOCK_NAME},
        "closed_form": cf,
        "pinocchio": pm,
        "ratios": ratios,
        "scaling": scaling,
        "targets": check_targets(TARGETS, measured),
        **engines,
    }


def _machine() -> dict[str, Any]:
    import pinocchio as pin

    try:
        import mujoco

        mj_version = mujoco.__version__
    except ImportError:
        mj_version = None
    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "mujoco": mj_version,
        "cpus": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,  #: at the start of the run
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
    }


def format_report(results: dict[str, Any]) -> str:
    """The measurements as plain-text tables, targets beside them."""
    cf, pm, sc = results["closed_form"], results["pinocchio"], results["scaling"]
    b = cf["inverse_dynamics_batch_us_per_sample"]
    lines = [
        f"pps3 bench ({'quick' if results['settings']['quick'] else 'full'}; medians of "
        f"{results['settings']['repeats']} repeats of the {results['settings']['clock']}; {results['machine']['cpus']} CPUs, numpy "
        f"{results['machine']['numpy']}, pinocchio {results['machine']['pinocchio']}, mujoco "
        f"{results['machine']['mujoco']}; load average {format(results['machine']['load_average_1min'] or float('nan'), '.2f')} at the start)",
        f"closed-form kernel: {results['kernel_backend']}",
        "",
        f"{'measurement':<58}{'closed form':>14}{'Pinocchio':>14}",
        f"{'inverse dynamics, batch N=4001 (us/sample)':<58}{b['4001']:>14.3f}{'':>14}",
        f"{'inverse dynamics, batch N=10000 (us/sample)':<58}{b['10000']:>14.3f}{'':>14}",
        f"{'inverse dynamics, batch N=100000 (us/sample)':<58}{b['100000']:>14.3f}{'':>14}",
        f"{'inverse dynamics, one sample from Python (us)':<58}{cf['inverse_dynamics_single_us']:>14.2f}{'':>14}",
        f"{'inverse dynamics, per sample of a ' + str(pm['samples']) + '-sample batch (us)':<58}{'':>14}"
        f"{pm['inverse_dynamics_us_per_sample']:>14.2f}",
        f"{'forward dynamics, one call (us)':<58}{cf['forward_dynamics_single_us']:>14.2f}"
        f"{pm['forward_dynamics_single_us']:>14.2f}",
        f"{'forward dynamics, batch N=4001 (us/sample)':<58}{cf['forward_dynamics_batch_4001_us_per_sample']:>14.3f}"
        f"{'':>14}",
        f"{'one RK4 step of the simulator (us)':<58}{cf['rk4_step_us']:>14.2f}{pm['rk4_step_us']:>14.2f}",
        f"{'simulation of ' + format(cf['simulation']['duration_s'], 'g') + ' s at 1 ms (s)':<58}"
        f"{cf['simulation']['seconds']:>14.3f}{pm['simulation']['seconds']:>14.3f}",
        "",
        "ratios: " + ", ".join(f"{k} {v:.3g}" for k, v in results["ratios"].items()),
        "",
        f"{'N':>9}{'s per call':>14}{'us/sample':>12}{'peak MB':>10}",
    ]
    for n, s, u, m in zip(sc["n"], sc["seconds"], sc["us_per_sample"], sc["peak_bytes"]):
        lines.append(f"{n:>9}{s:>14.3e}{u:>12.3f}{m / 1e6:>10.2f}")
    lines += [
        f"log-log slope of time over N (large N): {sc['loglog_slope_large_n']:.3f} (1 = linear); peak memory "
        f"at N={sc['n'][-1]}: {sc['peak_bytes'][-1] / 1e6:.1f} MB, output alone "
        f"{sc['output_bytes_largest_n'] / 1e6:.1f} MB",
        "",
    ]

    lines += format_targets(results["targets"])
    lines += ["", *format_engines(results)]
    if results["settings"]["quick"]:
        lines.append("(quick mode: small sizes, short simulation scaled to 4 s; not for reporting)")
    return "\n".join(lines)

r"""Bench rows of the compiled closed form, beside the numpy kernel, MuJoCo and the C export.

Each function returns rows ``{"key", "description", "unit", "value"}`` measured in this process
(medians of :func:`comparisons.bench.measure.median_time`, warm-up first; the compiled path is loaded
before anything is timed), on the paper trajectory's samples (Eqs. 52-54):

- :func:`compiled_rows`: one inverse- and one forward-dynamics call through
  :func:`pps3_pin.closed_form.dynamics.inverse_dynamics` / ``forward_dynamics`` with (3,) arrays, the raw
  float entry (:func:`pps3_pin.codegen.compiled.scalar_forward_dynamics`), inverse-dynamics batches of
  N = 4001, 1e4 and 1e5 and a forward-dynamics batch of 1e5 (us/sample, CPU time on one thread), the
  batches of 1e5 again split over the kernel's threads (:func:`pps3_pin.codegen.compiled.threads`; wall
  time, since the CPU time of a threaded call sums its threads), the 4 s paper simulation at
  1 ms (:func:`pps3_pin.engines.simulation.simulate` of the closed form: its RK4 loop in C), and the
  same calls on the numpy back end for the ratios. Warm figures: every compiled call is made once
  before timing (the first-call costs are :mod:`comparisons.bench.startup`'s);
- :func:`mujoco_rows`: MuJoCo's ``mj_forward`` / ``mj_inverse`` / ``mj_step`` on the same mechanism
  (:func:`pps3_pin.engines.mujoco.mujoco_costs`) when that model is installed, and the ratio of
  ``mj_forward`` to the compiled forward dynamics;
- :func:`c_export_rows`: per-call time of the ``pps3 export-c`` functions from a small C driver
  compiled with ``cc -O2`` (none when there is no compiler).

Rerun: ``python -c "from comparisons.bench.compiled import main; main()"``.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from pps3_pin.closed_form import backends, dynamics
from pps3_pin.codegen import compiled
from pps3_pin.mechanism.params import Params
from pps3_pin.closed_form.model import ClosedFormModel
from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, simulate
from pps3_pin.mechanism.trajectory import paper_trajectory

from comparisons.bench.measure import median_time, tiled, wall_clock

BATCHES = (4001, 10_000, 100_000)


def _row(key: str, description: str, unit: str, value: float) -> dict:
    return {"key": key, "description": description, "unit": unit, "value": float(value)}


def _numpy_kernel(fn):
    """``fn()`` on the numpy back end (the compiled kernel not used)."""
    with backends.using_backend("numpy"):
        return fn()


def _timings(p: Params, repeats: int, min_time: float, known: dict[str, float] | None = None,
             threaded: bool = False) -> dict[str, float]:
    """Warm per-call times (µs; batches µs/sample, on one thread) on the back end in use, keys as in ``known``
    (taken from there when given): ``id_single_us``, ``fd_single_us``, ``id_batch_N`` (N in :data:`BATCHES`),
    ``fd_batch_N`` (N = 100000); with ``threaded`` also ``id_batch_100000_threaded`` and
    ``fd_batch_100000_threaded``, the batches of 1e5 on the kernel's threads in wall time."""
    out = dict(known or {})
    tr = paper_trajectory(p)
    tau = dynamics.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, p)
    q, v, a, t = (x[1234].copy() for x in (tr.qa, tr.dqa, tr.ddqa, tau))
    calls = {
        "id_single_us": (lambda: dynamics.inverse_dynamics(q, v, a, p), 1),
        "fd_single_us": (lambda: dynamics.forward_dynamics(q, v, t, p), 1),
    }
    for n in BATCHES:
        x = [tiled(y, n) for y in (tr.qa, tr.dqa, tr.ddqa)]
        calls[f"id_batch_{n}"] = (lambda x=x: dynamics.inverse_dynamics(*x, p), n)
    xf = [tiled(y, 100_000) for y in (tr.qa, tr.dqa, tau)]
    calls["fd_batch_100000"] = (lambda: dynamics.forward_dynamics(*xf, p), 100_000)
    with compiled.using_threads(1):
        for key, (fn, n) in calls.items():
            if key not in out:
                out[key] = median_time(fn, repeats, min_time) / n * 1e6
    if threaded:
        for key in ("id_batch_100000", "fd_batch_100000"):
            fn, n = calls[key]
            out[f"{key}_threaded"] = median_time(fn, repeats, min_time, wall_clock) / n * 1e6
    return out


def compiled_rows(params: Params | None = None, repeats: int = 7, min_time: float = 0.2,
                  known: dict[str, float] | None = None) -> list[dict]:
    """The compiled path's single calls, batches and simulation, the numpy kernel's, and their ratios.

    ``known``: the compiled path's figures already measured in this process (the keys of
    ``_timings``: ``id_single_us``, ``fd_single_us``, ``id_batch_N`` for N in :data:`BATCHES`, µs),
    reused instead of measured again (``pps3 bench`` passes its own, so that one run prints one figure
    per measurement)."""
    p = Params.paper() if params is None else params
    if not compiled.available():
        return [_row("compiled_available", f"compiled path not in use: {compiled.status()}", "", 0.0)]
    tr = paper_trajectory(p)
    tau = dynamics.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, p)
    forces = PiecewiseLinear(tr.t, tau)
    simulate(Simulator(ClosedFormModel(p)), tr.qa[0], tr.dqa[0], forces, 0.0, 0.01, 1e-3)  # warm: first calls not timed
    c = _timings(p, repeats, min_time, known, threaded=True)
    threads = compiled.threads()
    n = _numpy_kernel(lambda: _timings(p, repeats, min_time))
    f = compiled.scalar_forward_dynamics(p)
    x = [*tr.qa[1234].tolist(), *tr.dqa[1234].tolist(), *tau[1234].tolist()]
    raw = median_time(lambda: f(*x), repeats, min_time) * 1e6
    sim = median_time(lambda: simulate(Simulator(ClosedFormModel(p)), tr.qa[0], tr.dqa[0], forces, 0.0, 4.0, 1e-3), 3, min_time)
    rows = [
        _row("compiled_id_single_us", "compiled inverse dynamics, one call, dynamics.inverse_dynamics((3,) arrays)",
             "us", c["id_single_us"]),
        _row("compiled_fd_single_us", "compiled forward dynamics, one call, dynamics.forward_dynamics((3,) arrays)",
             "us", c["fd_single_us"]),
        _row("compiled_fd_float_us", "compiled forward dynamics, one call of the float entry", "us", raw),
        *(_row(f"compiled_id_batch_{k}_us_per_sample", f"compiled inverse dynamics, batch N={k}", "us/sample",
               c[f"id_batch_{k}"]) for k in BATCHES),
        _row("compiled_fd_batch_100000_us_per_sample", "compiled forward dynamics, batch N=100000", "us/sample",
             c["fd_batch_100000"]),
        _row("compiled_threads", f"threads of the compiled batches of {2 * backends.native_module().MIN_SLICE} samples or more",
             "", threads),
        _row("compiled_id_batch_100000_threaded_us_per_sample",
             f"compiled inverse dynamics, batch N=100000 on {threads} thread(s), wall time", "us/sample",
             c["id_batch_100000_threaded"]),
        _row("compiled_fd_batch_100000_threaded_us_per_sample",
             f"compiled forward dynamics, batch N=100000 on {threads} thread(s), wall time", "us/sample",
             c["fd_batch_100000_threaded"]),
        _row("compiled_simulation_4s_s", "compiled RK4 simulation of the paper's 4 s at 1 ms", "s", sim),
        _row("numpy_id_single_us", "numpy kernel inverse dynamics, one call", "us", n["id_single_us"]),
        _row("numpy_fd_single_us", "numpy kernel forward dynamics, one call", "us", n["fd_single_us"]),
        *(_row(f"numpy_id_batch_{k}_us_per_sample", f"numpy kernel inverse dynamics, batch N={k}", "us/sample",
               n[f"id_batch_{k}"]) for k in BATCHES),
        _row("numpy_fd_batch_100000_us_per_sample", "numpy kernel forward dynamics, batch N=100000", "us/sample",
             n["fd_batch_100000"]),
        _row("ratio_fd_single_numpy_over_compiled", "forward dynamics one call, numpy / compiled", "x",
             n["fd_single_us"] / c["fd_single_us"]),
        _row("ratio_id_batch_100000_numpy_over_compiled", "batch N=100000, numpy / compiled", "x",
             n["id_batch_100000"] / c["id_batch_100000"]),
    ]
    return rows


def mujoco_rows(params: Params | None = None, rows: list[dict] | None = None) -> list[dict]:
    """MuJoCo's per-call costs on the same mechanism, and ``mj_forward`` over the compiled forward dynamics
    of ``rows`` (:func:`compiled_rows`, measured now if not given); empty if the MuJoCo model is not installed."""
    try:
        from pps3_pin.engines.mujoco import mujoco_costs
    except ImportError:
        return []
    p = Params.paper() if params is None else params
    mj = mujoco_costs(p)
    have = {r["key"]: r["value"] for r in (compiled_rows(p) if rows is None else rows)}
    out = [
        _row("mujoco_forward_us", "MuJoCo mj_forward (closures as soft constraints), one call", "us",
             mj["mj_forward_us"]),
        _row("mujoco_inverse_us", "MuJoCo mj_inverse, one call", "us", mj["mj_inverse_us"]),
        _row("mujoco_step_rk4_us", "MuJoCo mj_step (RK4), one step", "us", mj["mj_step_rk4_us"]),
    ]
    for key, what in (("compiled_fd_single_us", "(3,) arrays"), ("compiled_fd_float_us", "float entry")):
        if key in have:
            out.append(_row(f"ratio_mj_forward_over_{key[:-3]}", f"mj_forward / compiled forward dynamics, {what}",
                            "x", mj["mj_forward_us"] / have[key]))
    return out


_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "pps3_dynamics.h"

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts); /* CPU time, as the rest of the bench */
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv)
{
    static double x[4001][9];
    double out[9], sum = 0.0, best[3] = {1e9, 1e9, 1e9};
    long n, i, r, k;
    FILE *f = argc > 1 ? fopen(argv[1], "rb") : NULL;
    if (!f) return 1;
    n = (long)fread(x, sizeof x[0], 4001, f);
    fclose(f);
    for (r = 0; r < 7; ++r)
        for (k = 0; k < 3; ++k) {
            double t0 = now(), dt;
            for (i = 0; i < 20 * n; ++i) {
                const double *s = x[i % n];
                int code = k == 0 ? pps3_inverse_dynamics(s, s + 3, s + 6, out)
                         : k == 1 ? pps3_forward_dynamics(s, s + 3, s + 6, out) : pps3_mass_matrix(s, out);
                sum += out[0] + code;
            }
            dt = (now() - t0) / (20.0 * n);
            if (dt < best[k]) best[k] = dt;
        }
    printf("%.17g %.17g %.17g %.17g\n", best[0] * 1e6, best[1] * 1e6, best[2] * 1e6, sum);
    return 0;
}
"""


def c_export_rows(params: Params | None = None, cc: str | None = None) -> list[dict]:
    """Per-call time of the exported C functions (us, best of 7 rounds over the paper trajectory's 4001
    samples, ``cc -std=c99 -O2``); empty without a C compiler."""
    from pps3_pin.codegen import c as c_export

    cc = cc or shutil.which("cc")
    if cc is None:
        return []
    p = Params.paper() if params is None else params
    tr = paper_trajectory(p)
    tau = dynamics.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, p)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        c_export.write(p, d / "c")
        (d / "driver.c").write_text(_DRIVER, encoding="utf-8")
        np.concatenate([tr.qa, tr.dqa, tau], axis=1)[:4001].astype(float).tofile(d / "samples.bin")
        subprocess.run([cc, "-std=c99", "-O2", "-I", str(d / "c"), str(d / "driver.c"), str(d / "c" / "pps3_dynamics.c"),
                        "-o", str(d / "driver"), "-lm"], check=True, capture_output=True)
        res = subprocess.run([str(d / "driver"), str(d / "samples.bin")], check=True, capture_output=True, text=True)
    t_id, t_fd, t_m, _ = (float(v) for v in res.stdout.split())
    return [
        _row("c_inverse_dynamics_us", "exported C pps3_inverse_dynamics, one call (cc -O2)", "us", t_id),
        _row("c_forward_dynamics_us", "exported C pps3_forward_dynamics, one call (cc -O2)", "us", t_fd),
        _row("c_mass_matrix_us", "exported C pps3_mass_matrix, one call (cc -O2)", "us", t_m),
    ]


def format_rows(rows: list[dict]) -> str:
    """Rows as a plain-text table."""
    return "\n".join(f"{r['description'] + (' (' + r['unit'] + ')' if r['unit'] else ''):<84}{r['value']:>12.4g}"
                     for r in rows)


def main() -> None:  # pragma: no cover (a manual benchmark)
    rows = compiled_rows()
    print(format_rows(rows + mujoco_rows(rows=rows) + c_export_rows()))

r"""Whole-process bench rows (``pps3 bench``): command start-up and the closed form's first-call cost.

Each row ``{"key", "description", "unit", "value"}`` is measured in fresh Python processes
(``sys.executable``, the environment of this one), the median over ``runs`` processes:

- :func:`startup_rows`: wall time of ``pps3 --help``, ``closed-loop --help``, ``pps3 params -o -``
  and ``pps3 inverse-dynamics`` on the paper's 4001-row trajectory (written first by
  ``pps3 trajectory``), and the ratio of the last two (what the start-up costs beyond the
  arithmetic); beside them the CPU times (user + system, which other work on the machine
  inflates less than wall time);
- :func:`first_call_rows`: inside a fresh process, in CPU time of that process (as the warm
  figures, :data:`comparisons.bench.measure.clock`), the import of
  :mod:`pps3_pin.closed_form.dynamics` (with numpy; the kernel's back end is chosen on first use) and the first
  call of each kind (the first one choosing the back end): one forward-dynamics sample ((3,) arrays), an inverse-dynamics batch of 4001, the 4 s
  simulation at 1 ms. The warm figures of the other rows exclude these costs.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Python code running a console entry point: ``python -c CODE module args...``
_ENTRY = "import sys, importlib; sys.exit(importlib.import_module(sys.argv[1]).main(sys.argv[2:]))"

_FIRST_CALLS = r"""
import json, time
t0 = time.process_time()
import numpy as np
from pps3_pin.closed_form import backends, dynamics
from pps3_pin.mechanism.params import Params
t1 = time.process_time()
p = Params.paper()
q, v, f = np.full(3, 0.01), np.zeros(3), np.full(3, -20.0)
t2 = time.process_time()
dynamics.forward_dynamics(q, v, f, p)
t3 = time.process_time()
from pps3_pin.mechanism.trajectory import paper_trajectory
tr = paper_trajectory(p)
t4 = time.process_time()
tau = dynamics.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, p)
t5 = time.process_time()
from pps3_pin.closed_form.model import ClosedFormModel
from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, simulate
forces, sim = PiecewiseLinear(tr.t, tau), Simulator(ClosedFormModel(p))
t6 = time.process_time()
simulate(sim, tr.qa[0], tr.dqa[0], forces, 0.0, 4.0, 1e-3)
t7 = time.process_time()
print(json.dumps({"import_ms": (t1 - t0) * 1e3, "fd_single_us": (t3 - t2) * 1e6,
                  "id_batch_4001_ms": (t5 - t4) * 1e3, "simulation_4s_s": t7 - t6, "backend": backends.backend()}))
"""


def _row(key: str, description: str, unit: str, value: float) -> dict:
    return {"key": key, "description": description, "unit": unit, "value": float(value)}


def _wall(argv: list[str], runs: int) -> tuple[float, float]:
    """Median wall seconds and median CPU seconds (user + system) of ``runs`` processes ``argv`` (output
    discarded; a failure raises). CPU time suffers less than wall time from other work on the machine."""
    walls, cpus = [], []
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus)


def _command(module: str, *args: str) -> list[str]:
    return [sys.executable, "-c", _ENTRY, module, *args]


def startup_rows(runs: int = 5) -> list[dict]:
    """Whole-process times of the commands (module docstring), s, and the inverse-dynamics / params ratios."""
    pps3, closed_loop = "comparisons.cli.main", "closed_loop.cli.main"
    with tempfile.TemporaryDirectory() as tmp:
        traj = str(Path(tmp) / "trajectory.csv")
        subprocess.run(_command(pps3, "trajectory", "-o", traj), check=True, capture_output=True)
        _wall(_command(pps3, "inverse-dynamics", "-i", traj, "-o", "-"), 1)  # warm the file and bytecode caches
        params_s, params_cpu = _wall(_command(pps3, "params", "-o", "-"), runs)
        inverse_s, inverse_cpu = _wall(_command(pps3, "inverse-dynamics", "-i", traj, "-o", "-"), runs)
    help_s, help_cpu = _wall(_command(pps3, "--help"), runs)
    cl_help_s, cl_help_cpu = _wall(_command(closed_loop, "--help"), runs)
    return [
        _row("pps3_help_s", "pps3 --help, whole process", "s", help_s),
        _row("closed_loop_help_s", "closed-loop --help, whole process", "s", cl_help_s),
        _row("pps3_params_s", "pps3 params -o -, whole process", "s", params_s),
        _row("inverse_dynamics_4001_s", "pps3 inverse-dynamics, the 4001-row trajectory to stdout, whole process", "s",
             inverse_s),
        _row("inverse_dynamics_over_params", "pps3 inverse-dynamics (4001 rows) / pps3 params, whole process", "x",
             inverse_s / params_s),
        _row("pps3_help_cpu_s", "pps3 --help, CPU time (user + system)", "s", help_cpu),
        _row("closed_loop_help_cpu_s", "closed-loop --help, CPU time (user + system)", "s", cl_help_cpu),
        _row("inverse_dynamics_over_params_cpu", "pps3 inverse-dynamics (4001 rows) / pps3 params, CPU time", "x",
             inverse_cpu / params_cpu),
    ]


def first_call_rows(runs: int = 3) -> list[dict]:
    """The first-call costs of the closed form in fresh processes (module docstring), medians of ``runs``."""
    got = []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", _FIRST_CALLS], check=True, capture_output=True, text=True,
                             env=os.environ.copy())
        got.append(json.loads(out.stdout))
    med = {k: statistics.median(g[k] for g in got) for k in got[0] if k != "backend"}
    on = f"fresh process, {got[0]['backend']} kernel"
    return [
        _row("first_import_ms", f"import of pps3_pin.closed_form.dynamics with numpy ({on})", "ms", med["import_ms"]),
        _row("first_fd_single_us", f"first forward-dynamics call, (3,) arrays ({on})", "us", med["fd_single_us"]),
        _row("first_id_batch_4001_ms", f"first inverse-dynamics batch N=4001 ({on})", "ms", med["id_batch_4001_ms"]),
        _row("first_simulation_4s_s", f"first 4 s simulation at 1 ms ({on})", "s", med["simulation_4s_s"]),
    ]

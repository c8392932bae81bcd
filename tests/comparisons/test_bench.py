"""``pps3 bench --quick``: every field of the JSON is there and consistent (no timing thresholds)."""

import json
import math
import shutil

import numpy as np
import pytest

from comparisons.bench.engines import PAPER_STEPS, TARGETS_COMPILED, check_targets
from comparisons.bench.timings import TARGETS, format_report, peak_memory
from comparisons.cli.main import main
from pps3_pin.closed_form import backends
from pps3_pin.codegen import compiled

FIELDS = {
    "machine": {"python", "numpy", "pinocchio", "mujoco", "cpus", "platform", "processor", "load_average_1min"},
    "settings": {"quick", "repeats", "min_time_s", "sim_repeats", "clock"},
    "closed_form": {"inverse_dynamics_batch_us_per_sample", "inverse_dynamics_single_us", "forward_dynamics_single_us",
                    "forward_dynamics_batch_4001_us_per_sample", "rk4_step_us", "simulation"},
    "pinocchio": {"inverse_dynamics_us_per_sample", "samples", "forward_dynamics_single_us", "rk4_step_us",
                  "simulation"},
    "ratios": {"inverse_dynamics_pinocchio_over_closed_form_batch",
               "inverse_dynamics_pinocchio_over_closed_form_single", "closed_form_single_over_batch", "forward_dynamics_pinocchio_over_closed_form",
               "rk4_step_pinocchio_over_closed_form", "simulation_pinocchio_over_closed_form"},
    "scaling": {"n", "seconds", "us_per_sample", "peak_bytes", "loglog_slope_large_n", "output_bytes_largest_n",
                "peak_bytes_per_sample_largest_n"},
    "mujoco": {"mj_forward_us", "mj_inverse_us", "mj_step_rk4_us", "rk4_step_us", "inverse_dynamics_us",
               "forward_dynamics_us", "build_ms"},
    "mujoco_ratios": {"mj_forward_over_closed_form_forward_single", "mj_forward_over_closed_form_forward_float",
                      "mj_forward_over_closed_form_forward_batch_4001", "mj_inverse_over_closed_form_inverse_single",
                      "mj_inverse_over_closed_form_inverse_batch_4001", "mj_step_over_closed_form_rk4_step",
                      "mj_step_4000_over_closed_form_simulation_4s"},
}
LISTS = ("targets", "compiled_targets", "compiled", "c_export", "first_call", "startup")
COMPILED = {"compiled_id_single_us", "compiled_fd_single_us", "compiled_fd_float_us", "compiled_simulation_4s_s",
            *(f"{w}_id_batch_{n}_us_per_sample" for w in ("compiled", "numpy") for n in (4001, 10000, 100000)),
            "numpy_id_single_us", "numpy_fd_single_us", "ratio_fd_single_numpy_over_compiled",
            "compiled_fd_batch_100000_us_per_sample", "numpy_fd_batch_100000_us_per_sample", "compiled_threads",
            "compiled_id_batch_100000_threaded_us_per_sample", "compiled_fd_batch_100000_threaded_us_per_sample",
            "ratio_id_batch_100000_numpy_over_compiled"}
SIMULATION = {"duration_s", "step_s", "steps", "seconds", "seconds_per_4s"}


def positive(x):
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def test_bench_quick_json_has_every_field(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    data = json.loads(path.read_text())
    assert set(data) == set(FIELDS) | set(LISTS) | {"kernel_backend"}
    assert data["kernel_backend"] == backends.backend_status() and f"closed-form kernel: {backends.backend()}" in out
    for section, keys in FIELDS.items():
        assert set(data[section]) == keys, section
    assert data["settings"]["quick"] is True
    cf, pm, sc = data["closed_form"], data["pinocchio"], data["scaling"]
    assert set(cf["inverse_dynamics_batch_us_per_sample"]) == {"4001", "10000", "100000"}
    for model in (cf, pm):
        assert set(model["simulation"]) == SIMULATION
        assert model["simulation"]["steps"] == round(model["simulation"]["duration_s"] / 1e-3)
        assert all(positive(v) for k, v in model.items() if k.endswith("_us"))
    assert all(positive(v) for v in cf["inverse_dynamics_batch_us_per_sample"].values())
    assert all(positive(v) for v in data["ratios"].values())
    # the ratios are the quotients of the reported measurements
    r = data["ratios"]["inverse_dynamics_pinocchio_over_closed_form_batch"]
    assert math.isclose(r, pm["inverse_dynamics_us_per_sample"] / cf["inverse_dynamics_batch_us_per_sample"]["100000"])
    assert sc["n"] == sorted(sc["n"]) and sc["n"][0] == 1
    assert len(sc["seconds"]) == len(sc["us_per_sample"]) == len(sc["peak_bytes"]) == len(sc["n"])
    np.testing.assert_allclose(np.array(sc["seconds"]) / np.array(sc["n"]) * 1e6, sc["us_per_sample"])
    assert sc["output_bytes_largest_n"] == 24 * sc["n"][-1]
    assert sc["peak_bytes"][-1] >= sc["output_bytes_largest_n"]  # the result array itself is traced
    assert [t["name"] for t in data["targets"]] == [t[0] for t in TARGETS]
    for t in data["targets"]:
        assert set(t) == {"name", "description", "unit", "measured", "target", "met"}
        assert isinstance(t["met"], bool) and positive(t["measured"])
        assert t["description"] in out
    assert out == format_report(data) + "\n"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    assert main(["bench", "--quick", "--json", str(path)]) == 0
    return json.loads(path.read_text())


@pytest.mark.skipif(backends.backend() != "compiled", reason=f"compiled path not in use: {backends.backend_status()}")
def test_bench_quick_engine_rows_ratios_and_compiled_targets(quick, capsys):
    """The compiled, C-export and MuJoCo rows of the same run, their ratios and the compiled path's targets."""
    data, out = quick, format_report(quick)
    rows = {r["key"]: r for r in data["compiled"]}
    assert set(rows) == COMPILED
    for r in data["compiled"] + data["c_export"]:
        assert set(r) == {"key", "description", "unit", "value"} and positive(r["value"]) and r["description"] in out
    if shutil.which("cc"):
        assert [r["key"] for r in data["c_export"]] == ["c_inverse_dynamics_us", "c_forward_dynamics_us",
                                                        "c_mass_matrix_us"]
    mj, cf, ratios = data["mujoco"], data["closed_form"], data["mujoco_ratios"]
    # the default path is the compiled one: one figure per measurement, not two
    assert rows["compiled_id_single_us"]["value"] == cf["inverse_dynamics_single_us"]
    assert rows["compiled_id_batch_10000_us_per_sample"]["value"] == cf["inverse_dynamics_batch_us_per_sample"]["10000"]
    assert all(positive(v) for v in mj.values()) and all(positive(v) for v in ratios.values())
    # each ratio is MuJoCo's cost over the closed form's, both from this run
    assert math.isclose(ratios["mj_forward_over_closed_form_forward_single"],
                        mj["mj_forward_us"] / cf["forward_dynamics_single_us"])
    assert math.isclose(ratios["mj_forward_over_closed_form_forward_float"],
                        mj["mj_forward_us"] / rows["compiled_fd_float_us"]["value"])
    assert math.isclose(ratios["mj_forward_over_closed_form_forward_batch_4001"],
                        mj["mj_forward_us"] / cf["forward_dynamics_batch_4001_us_per_sample"])
    assert math.isclose(ratios["mj_step_4000_over_closed_form_simulation_4s"],
                        mj["mj_step_rk4_us"] * PAPER_STEPS * 1e-6 / rows["compiled_simulation_4s_s"]["value"])
    assert [t["name"] for t in data["compiled_targets"]] == [t[0] for t in TARGETS_COMPILED]
    by_name = {t["name"]: t for t in data["compiled_targets"]}
    # the batch targets: the batches of 1e5 on the kernel's threads, in wall time
    assert rows["compiled_threads"]["value"] == compiled.threads() >= 1
    assert f"on {compiled.threads()} thread(s), wall time" in rows["compiled_fd_batch_100000_threaded_us_per_sample"]["description"]
    assert by_name["fd_batch_100000_us"]["measured"] == rows["compiled_fd_batch_100000_threaded_us_per_sample"]["value"]
    assert by_name["id_batch_100000_us"]["measured"] == rows["compiled_id_batch_100000_threaded_us_per_sample"]["value"]
    assert by_name["mj_forward_over_fd_single"]["measured"] == ratios["mj_forward_over_closed_form_forward_single"]
    assert by_name["mj_inverse_over_id_single"]["measured"] == ratios["mj_inverse_over_closed_form_inverse_single"]
    start = {r["key"]: r["value"] for r in data["startup"]}
    assert math.isclose(start["inverse_dynamics_over_params"], start["inverse_dynamics_4001_s"] / start["pps3_params_s"])
    assert by_name["pps3_help_s"]["measured"] == start["pps3_help_s"]
    first = {r["key"]: r for r in data["first_call"]}
    assert set(first) == {"first_import_ms", "first_fd_single_us", "first_id_batch_4001_ms", "first_simulation_4s_s"}
    assert all(f"{backends.backend()} kernel" in r["description"] for r in first.values())
    for r in data["first_call"] + data["startup"]:
        assert set(r) == {"key", "description", "unit", "value"} and positive(r["value"]) and r["description"] in out
    for t in data["compiled_targets"]:
        assert positive(t["measured"]) and isinstance(t["met"], bool) and t["description"] in out
        value = float(t["target"].split()[1])
        assert t["met"] == (t["measured"] <= value if t["target"].startswith("<=") else t["measured"] >= value)
    for heading in ("MuJoCo on the same mechanism", "MuJoCo / closed form", "compiled-path target",
                    "first calls in a fresh process", "whole processes"):
        assert heading in out


def test_targets_not_measured_are_not_met():
    rows = check_targets((("a", "a thing", "us", "<=", 1.0), ("b", "b thing", "x", ">=", 5.0),
                          ("c", "c thing", "s", "<", 2.0)), {"a": None, "b": 5.0, "c": 2.0})
    assert [r["met"] for r in rows] == [False, True, False] and rows[0]["measured"] is None


def test_bench_refuses_to_overwrite_without_force(tmp_path, capsys):
    path = tmp_path / "bench.json"
    path.write_text("keep")
    assert main(["bench", "--quick", "--json", str(path)]) == 2
    assert "--force" in capsys.readouterr().err and path.read_text() == "keep"


def test_peak_memory_sees_an_allocation():
    assert peak_memory(lambda: np.ones(500_000)) >= 4_000_000

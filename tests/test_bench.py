"""``pps3 bench --quick``: every field of the JSON is there and consistent (no timing thresholds)."""

import json
import math

import numpy as np

from comparisons.bench.timings import TARGETS, format_report, peak_memory
from pps3_cli.main import main

FIELDS = {
    "machine": {"python", "numpy", "pinocchio", "cpus", "platform", "processor"},
    "settings": {"quick", "repeats", "min_time_s", "sim_repeats"},
    "closed_form": {"inverse_dynamics_batch_us_per_sample", "inverse_dynamics_single_us", "forward_dynamics_single_us",
                    "rk4_step_us", "simulation"},
    "pinocchio": {"inverse_dynamics_us_per_sample", "samples", "forward_dynamics_single_us", "rk4_step_us",
                  "simulation"},
    "ratios": {"inverse_dynamics_pinocchio_over_closed_form_batch",
               "inverse_dynamics_pinocchio_over_closed_form_single", "closed_form_single_over_batch", "forward_dynamics_pinocchio_over_closed_form",
               "rk4_step_pinocchio_over_closed_form", "simulation_pinocchio_over_closed_form"},
    "scaling": {"n", "seconds", "us_per_sample", "peak_bytes", "loglog_slope_large_n", "output_bytes_largest_n",
                "peak_bytes_per_sample_largest_n"},
}  # fmt: skip
SIMULATION = {"duration_s", "step_s", "steps", "seconds", "seconds_per_4s"}


def positive(x):
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def test_bench_quick_json_has_every_field(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    data = json.loads(path.read_text())
    assert set(data) == set(FIELDS) | {"targets"}
    for section, keys in FIELDS.items():
        assert set(data[section]) == keys, section
    assert data["settings"]["quick"] is True
    cf, pm, sc = data["closed_form"], data["pinocchio"], data["scaling"]
    assert set(cf["inverse_dynamics_batch_us_per_sample"]) == {"4001", "100000"}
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


def test_bench_refuses_to_overwrite_without_force(tmp_path, capsys):
    path = tmp_path / "bench.json"
    path.write_text("keep")
    assert main(["bench", "--quick", "--json", str(path)]) == 2
    assert "--force" in capsys.readouterr().err and path.read_text() == "keep"


def test_peak_memory_sees_an_allocation():
    assert peak_memory(lambda: np.ones(500_000)) >= 4_000_000

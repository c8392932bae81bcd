"""The 3PPS closed form as a user model of ``closed-loop compare urdf/pps3.urdf``: equal to both engines."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from closed_loop.cli.main import main
from pps3_pin.engines.closed_loop_user import ClosedLoopUserModel

URDF = Path(__file__).resolve().parents[2] / "urdf" / "pps3.urdf"
SPEC = "pps3_pin.engines.closed_loop_user:model"


def test_the_closed_form_agrees_with_both_engines_to_1e_12(capfd, tmp_path):
    code = main(["compare", str(URDF), "--engines", "pinocchio,pinocchio-constraint,mujoco", "--model", SPEC,
                 "--samples", "12", "--jobs", "1", "--tolerance", "1e-12",
                 "-o", str(tmp_path / "r.json")])
    out, err = capfd.readouterr()
    assert code == 0, out
    result = json.loads((tmp_path / "r.json").read_text())
    assert {"pinocchio", "pinocchio-constraint", "mujoco", SPEC} == set(result["engines"])
    for pair in result["pairs"]:
        if SPEC in pair["engines"]:
            for key in ("inverse_dynamics", "forward_dynamics", "mass_matrix"):
                assert 0.0 < pair["quantities"][key]["relative"] <= 1e-12, (pair["error"], key)


def test_columns_are_mapped_by_name():
    rng = np.random.default_rng(0)
    q = rng.uniform(0.005, 0.015, (4, 3))
    dq, ddq = rng.normal(0, 0.01, (4, 3)), rng.normal(0, 0.5, (4, 3))
    ordered = ClosedLoopUserModel()
    shuffled = ClosedLoopUserModel(independent=("active_3", "active_1", "active_2"))
    perm = [2, 0, 1]  # column k of the shuffled layout holds coordinate perm[k]
    tau = ordered.inverse_dynamics(q, dq, ddq)
    assert np.allclose(shuffled.inverse_dynamics(q[:, perm], dq[:, perm], ddq[:, perm]), tau[:, perm], rtol=0, atol=1e-13)
    M = ordered.mass_matrix(q)
    assert np.allclose(shuffled.mass_matrix(q[:, perm]), M[:, perm][:, :, perm], rtol=0, atol=1e-15)

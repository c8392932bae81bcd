"""Parameter extremes: the three engines accept and refuse the same parameter sets. Inside the ranges of
:data:`pps3_pin.mechanism.params.RANGES` every engine builds the mechanism and gives finite results that
agree; just outside them :class:`Params` refuses in one line naming the key, and so does every command."""

from __future__ import annotations

import numpy as np
import pytest

from comparisons.cli.main import main
from pps3_pin.engines.registry import MODEL_NAMES, get_model
from pps3_pin.errors import ParameterError
from pps3_pin.mechanism.params import RANGES, TOML_KEYS, Params

PAPER = Params.paper()
LIGHT, HEAVY = 1e-12, 1e4
#: corners of the accepted ranges (each one a parameter set every engine must handle)
CORNERS = {
    "small and light": dict(r=1e-3, H=1e-3, m_active=np.full(3, LIGHT), m_passive=np.full(3, LIGHT),
                            m_platform=LIGHT, inertia_platform=np.eye(3) * 1e-12, stiffness=np.zeros(3)),
    "large and heavy": dict(r=10.0, H=10.0, m_active=np.full(3, HEAVY), m_passive=np.full(3, HEAVY), m_platform=HEAVY,
                            inertia_platform=np.eye(3) * 1e4, stiffness=np.full(3, 1e9),
                            gravity=np.array([1e4, -1e4, 1e4]), com_platform=np.array([10.0, -10.0, 10.0])),
    "light legs, heavy platform": dict(m_passive=np.full(3, LIGHT), m_platform=HEAVY, inertia_platform=np.eye(3) * 1e4),
    "long strokes": dict(active_stroke=np.array([-10.0, 10.0]), passive_range=np.array([-10.0, 10.0])),
}


@pytest.mark.parametrize("corner", list(CORNERS))
def test_every_engine_gives_finite_agreeing_results_at_the_corners(corner):
    p = PAPER.replace(**CORNERS[corner])
    mid = float(np.mean(p.active_stroke))
    qa = np.array([[mid] * 3])  # zero tilt: inside the workspace for every geometry
    dqa, ddqa = np.full((1, 3), 0.5), np.full((1, 3), 2.0)
    results = {}
    for name in MODEL_NAMES:
        model = get_model(name, p)
        tau = np.asarray(model.inverse_dynamics(qa, dqa, ddqa))
        acc = np.asarray(model.forward_dynamics(qa, dqa, tau))
        assert np.isfinite(tau).all() and np.isfinite(acc).all(), (corner, name, tau, acc)
        results[name] = tau
    scale = np.abs(results["closed-form"]).max() + 1e-300
    for name, tau in results.items():
        assert np.abs(tau - results["closed-form"]).max() <= 1e-6 * scale, (corner, name, tau)


BEYOND = [
    ("gravity_m_per_s2", dict(gravity=np.array([0.0, 0.0, 1e308]))),
    ("platform_mass_kg", dict(m_platform=1e300)),
    ("active_slider_mass_kg", dict(m_active=np.array([1.0, 1.0, 2e4]))),
    ("passive_slider_mass_kg", dict(m_passive=np.array([0.0, 1.0, 1.0]))),
    ("flexure_stiffness_N_per_m", dict(stiffness=np.full(3, 1e300))),
    ("platform_com_m", dict(com_platform=np.array([0.0, 0.0, 1e300]))),
    ("radius_m", dict(r=1e-6)),
    ("home_height_m", dict(H=11.0)),
    ("platform_inertia_kg_m2", dict(inertia_platform=np.eye(3) * 1e300)),
    ("platform_inertia_kg_m2", dict(inertia_platform=np.eye(3) * 1e-13)),
    ("active_stroke_m", dict(active_stroke=np.array([-1e300, 1e300]))),
]


@pytest.mark.parametrize("key, change", BEYOND)
def test_just_outside_a_range_is_refused_naming_the_key(key, change):
    with pytest.raises(ParameterError, match=f"parameter '{key}'"):
        PAPER.replace(**change)


def test_every_key_has_a_range():
    assert set(RANGES) == set(TOML_KEYS)
    assert all(lo <= (np.asarray(PAPER.to_dict()[k]) ).min() and np.asarray(PAPER.to_dict()[k]).max() <= hi
               for k, (lo, hi, _) in RANGES.items())


@pytest.mark.parametrize("key, value", [("gravity_m_per_s2", "[0.0, 0.0, 1e308]"), ("platform_mass_kg", "1e300"),
                                        ("flexure_stiffness_N_per_m", "[1e300, 1e300, 1e300]"),
                                        ("platform_com_m", "[0.0, 0.0, 1e300]"), ("radius_m", "1e-06")])
@pytest.mark.parametrize("argv", [["inverse-dynamics", "--model", m] for m in MODEL_NAMES] + [["view"], ["urdf"]])
def test_every_command_and_engine_refuses_the_same_sets_in_one_line(tmp_path, capsys, key, value, argv):
    toml = tmp_path / "p.toml"
    toml.write_text("\n".join(f"{key} = {value}" if line.startswith(key + " =") else line
                              for line in PAPER.to_toml().splitlines()) + "\n")
    traj = tmp_path / "traj.csv"
    traj.write_text("t,qa1,qa2,qa3,dqa1,dqa2,dqa3,ddqa1,ddqa2,ddqa3\n0,0.0125,0.0125,0.0125,0,0,0,0,0,0\n")
    out = tmp_path / "out"
    io = {"inverse-dynamics": ["-i", traj, "-o", out], "view": ["--joints", "0.01,0.01,0.01", "--html", out],
          "urdf": ["-o", out]}[argv[0]]
    code = main([str(a) for a in [*argv, *io, "--params", toml]])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and f"parameter '{key}'" in lines[0] and "Traceback" not in captured.err
    assert not out.exists()

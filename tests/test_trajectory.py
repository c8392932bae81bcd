import math

import numpy as np

from pps3_pin import kinematics as K
from pps3_pin.flexure import flexure_stiffness, leaf_width_for_stiffness
from pps3_pin.trajectory import paper_trajectory

import pytest
from pps3_pin.errors import ParameterError


def test_eqs_52_54_sampling_and_values(params):
    tr = paper_trajectory(params)
    assert tr.t.shape == (4001,) and tr.t[0] == 0.0 and tr.t[-1] == 4.0
    s8 = math.sin(math.radians(8))
    i = 1500  # t = 1.5 s
    assert tr.pose[i, 0] == pytest.approx(math.cos(math.pi * 1.5) * s8, abs=1e-16)
    assert tr.pose[i, 1] == pytest.approx(math.sin(math.pi * 1.5) * s8, abs=1e-16)
    assert tr.pose[i, 2] == pytest.approx(2e-3 * math.cos(2 * math.pi * 1.5) + 195.5e-3, abs=1e-16)
    np.testing.assert_allclose(np.hypot(tr.pose[:, 0], tr.pose[:, 1]), s8, rtol=1e-15)


def test_derivatives_are_exact(params):
    tr = paper_trajectory(params, step=1e-4, duration=0.01)
    fine = paper_trajectory(params, step=1e-6, duration=0.01)
    k = np.arange(1, 100) * 100  # fine samples at the coarse times
    d = (fine.qa[k + 1] - fine.qa[k - 1]) / 2e-6
    np.testing.assert_allclose(d, tr.dqa[1:100], atol=1e-9)
    dd = (fine.dqa[k + 1] - fine.dqa[k - 1]) / 2e-6
    np.testing.assert_allclose(dd, tr.ddqa[1:100], atol=1e-8)


def test_joint_motion_within_stroke_and_consistent(params):
    tr = paper_trajectory(params)
    K.check_workspace(tr.qa, params)
    assert tr.qa.min() > 0 and tr.qa.max() < 0.025  # Section 3.2: within 25 mm
    np.testing.assert_allclose(K.forward(tr.qa, params), tr.pose, atol=1e-16)


def test_eq55_flexure_stiffness():
    # 2 E b h^3 / L^3 for aluminium-like numbers
    k = flexure_stiffness(E=70e9, b=10e-3, h=0.5e-3, L=30e-3)
    assert k == pytest.approx(2 * 70e9 * 10e-3 * 0.5e-3**3 / 30e-3**3, rel=1e-15)
    assert leaf_width_for_stiffness(k, 70e9, 10e-3, 30e-3) == pytest.approx(0.5e-3, rel=1e-14)
    np.testing.assert_allclose(flexure_stiffness(70e9, 10e-3, np.array([0.5e-3, 1e-3]), 30e-3)[1] / k, 8.0)
    with pytest.raises(ParameterError, match="'L'"):
        flexure_stiffness(70e9, 10e-3, 0.5e-3, 0.0)

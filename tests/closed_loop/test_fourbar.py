"""closed_loop on a planar four-bar crank-rocker, checked against its inverse dynamics by hand.

The reference is independent of Pinocchio: circle-intersection position analysis,
loop-closure velocity and acceleration analysis, and the virtual-power balance
tau * w2 = sum_i m_i (a_Gi - g) . v_Gi + I_i alpha_i w_i + k (th4 - rest) w4
for uniform bars. The tree is cut at the coupler-rocker pin, closed by a 3D point
closure whose out-of-plane row is redundant (exercises the least-squares paths).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl

# crank a, coupler b, rocker c, ground d (Grashof crank-rocker), masses, spring, gravity
A, B, C, D = 0.10, 0.35, 0.30, 0.40
M2, M3, M4 = 2.0, 1.2, 1.0
K_SPRING, REST = 3.0, 1.2  # N m/rad, rad
GRAVITY = np.array([0.0, -9.81, 0.0])


def _bar(mass: float, length: float) -> pin.Inertia:
    """Uniform bar along local x from 0 to length."""
    izz = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([length / 2.0, 0.0, 0.0]), np.diag([1e-6, izz, izz]))


def fourbar_tree(a: float = A, b: float = B, c: float = C, d: float = D) -> pin.Model:
    model = pin.Model()
    crank = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "crank")
    model.appendBodyToJoint(crank, _bar(M2, a), pin.SE3.Identity())
    coupler = model.addJoint(crank, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([a, 0, 0])), "coupler")
    model.appendBodyToJoint(coupler, _bar(M3, b), pin.SE3.Identity())
    rocker = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([d, 0, 0])), "rocker")
    model.appendBodyToJoint(rocker, _bar(M4, c), pin.SE3.Identity())
    for name, joint, x in (("coupler_tip", coupler, b), ("rocker_tip", rocker, c)):
        model.addFrame(pin.Frame(name, joint, pin.SE3(np.eye(3), np.array([x, 0, 0])), pin.FrameType.OP_FRAME))
    return model


def fourbar(**geometry: float) -> cl.ClosedLoopMechanism:
    return cl.ClosedLoopMechanism(
        fourbar_tree(**geometry),
        [cl.PointClosure("coupler_tip", "rocker_tip")],
        ["crank"],
        [cl.JointSpring("rocker", K_SPRING, REST)],
        gravity=GRAVITY,
    )


def _i(th: float) -> np.ndarray:  # i e^{i th} as a 2-vector
    return np.array([-np.sin(th), np.cos(th)])


def _e(th: float) -> np.ndarray:
    return np.array([np.cos(th), np.sin(th)])


def reference(th2: float, w2: float, al2: float) -> dict[str, float]:
    """Angles, rates and crank torque of the open (rocker tip above ground) branch, by hand."""
    pa, o4 = A * _e(th2), np.array([D, 0.0])
    s = np.linalg.norm(o4 - pa)
    x = (s**2 + B**2 - C**2) / (2 * s)  # distance from A along A->O4 to the chord
    h = np.sqrt(B**2 - x**2)
    u = (o4 - pa) / s
    n = np.array([-u[1], u[0]])
    pb = pa + x * u + h * n
    if pb[1] < 0:
        pb = pa + x * u - h * n
    th3 = np.arctan2(*(pb - pa)[::-1])
    th4 = np.arctan2(*(pb - o4)[::-1])
    # velocities: a w2 i e2 + b w3 i e3 = c w4 i e4
    Mv = np.column_stack([B * _i(th3), -C * _i(th4)])
    w3, w4 = np.linalg.solve(Mv, -A * w2 * _i(th2))
    # accelerations: derivative of the velocity loop
    rhs = -A * al2 * _i(th2) + A * w2**2 * _e(th2) + B * w3**2 * _e(th3) - C * w4**2 * _e(th4)
    al3, al4 = np.linalg.solve(Mv, rhs)
    h3, h4 = w3 / w2, w4 / w2  # velocity ratios (kinematic coefficients)
    g = GRAVITY[:2]
    bodies = [  # (mass, I_G, a_G, dv_G/dw2, alpha, dw/dw2)
        (M2, M2 * A**2 / 12, A / 2 * (al2 * _i(th2) - w2**2 * _e(th2)), A / 2 * _i(th2), al2, 1.0),
        (
            M3,
            M3 * B**2 / 12,
            A * (al2 * _i(th2) - w2**2 * _e(th2)) + B / 2 * (al3 * _i(th3) - w3**2 * _e(th3)),
            A * _i(th2) + B / 2 * h3 * _i(th3),
            al3,
            h3,
        ),
        (M4, M4 * C**2 / 12, C / 2 * (al4 * _i(th4) - w4**2 * _e(th4)), C / 2 * h4 * _i(th4), al4, h4),
    ]
    tau = sum(m * (aG - g) @ dv + I * al * dw for m, I, aG, dv, al, dw in bodies)
    tau += K_SPRING * (th4 - REST) * h4
    return {"th2": th2, "th3": th3, "th4": th4, "w3": w3, "w4": w4, "al3": al3, "al4": al4, "tau": tau}


@pytest.fixture(scope="module")
def sweep():
    """A full crank turn with random crank rates, the reference, and a first guess 0.05 rad off."""
    rng = np.random.default_rng(7)
    th2 = np.linspace(0.0, 2 * np.pi, 73)
    w2, al2 = rng.uniform(-3, 3, th2.size), rng.uniform(-20, 20, th2.size)
    ref = [reference(*x) for x in zip(th2, w2, al2)]
    r0 = ref[0]
    guess = np.array([r0["th2"], r0["th3"] - r0["th2"] + 0.05, r0["th4"] - 0.05])
    return th2[:, None], w2[:, None], al2[:, None], ref, guess


def test_assembly_matches_geometry_and_closes_the_loop(sweep):
    th2, _, _, ref, guess = sweep
    mech = fourbar()
    q = mech.assemble(th2, guess)
    assert q.shape == (73, 3)
    want = np.array([[r["th2"], r["th3"] - r["th2"], r["th4"]] for r in ref])
    assert np.abs(np.angle(np.exp(1j * (q - want)))).max() < 1e-12
    assert np.abs(mech.residuals(q).position).max() < 1e-12


def test_complete_gives_the_loop_rates(sweep):
    th2, w2, al2, ref, guess = sweep
    mech = fourbar()
    q, v, a = mech.complete(th2, w2, al2, guess)
    want_v = np.array([[x, r["w3"] - x, r["w4"]] for x, r in zip(w2[:, 0], ref)])
    want_a = np.array([[x, r["al3"] - x, r["al4"]] for x, r in zip(al2[:, 0], ref)])
    np.testing.assert_allclose(v, want_v, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a, want_a, rtol=0, atol=1e-8)
    res = mech.residuals(q, v, a)
    assert max(np.abs(res.velocity).max(), np.abs(res.acceleration).max()) < 1e-10


@pytest.mark.parametrize("method", ["kkt", "tangent"])
def test_inverse_dynamics_matches_virtual_work(sweep, method):
    th2, w2, al2, ref, guess = sweep
    tau, lam = fourbar().inverse_dynamics(th2, w2, al2, method=method, guess=guess)
    assert tau.shape == (73, 1) and lam.shape == (73, 3)
    want = np.array([r["tau"] for r in ref])
    assert np.abs(want).max() > 0.5  # the check is not vacuous
    np.testing.assert_allclose(tau[:, 0], want, rtol=0, atol=1e-9)


def test_kkt_and_tangent_paths_agree(sweep):
    th2, w2, al2, _, guess = sweep
    mech = fourbar()
    t1, l1 = mech.inverse_dynamics(th2, w2, al2, "kkt", guess)
    t2, l2 = mech.inverse_dynamics(th2, w2, al2, "tangent", guess)
    np.testing.assert_allclose(t1, t2, rtol=0, atol=1e-10)
    # the pin force is unique in the plane; the out-of-plane row is redundant (least norm: 0)
    np.testing.assert_allclose(l1[:, :2], l2[:, :2], rtol=0, atol=1e-9)
    assert np.abs(l1[:, 2]).max() < 1e-9 and np.abs(l2[:, 2]).max() < 1e-9


def test_inverse_then_forward_dynamics_returns_the_acceleration(sweep):
    th2, w2, al2, _, guess = sweep
    mech = fourbar()
    q, v, a = mech.complete(th2, w2, al2, guess)
    tau, lam = mech.inverse_dynamics(th2, w2, al2, guess=guess)
    a_fd, lam_fd = mech.forward_dynamics_tree(q, v, tau)
    np.testing.assert_allclose(a_fd, a, rtol=0, atol=1e-10)
    np.testing.assert_allclose(lam_fd[:, :2], lam[:, :2], rtol=0, atol=1e-8)
    # the same from the actuated state (assembly and v = G dqa inside)
    a_act, lam_act = mech.forward_dynamics(th2, w2, tau, guess)
    np.testing.assert_allclose(a_act, a_fd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lam_act, lam_fd, rtol=0, atol=1e-10)


def test_reduced_mass_matrix_is_the_kinetic_energy_metric(sweep):
    th2, w2, _, ref, guess = sweep
    Mr = fourbar().mass_matrix(th2, guess)[:, 0, 0]
    # T = 1/2 Mr w2^2 with T from the bars' COM velocities and rotations
    h3 = np.array([r["w3"] for r in ref]) / w2[:, 0]
    h4 = np.array([r["w4"] for r in ref]) / w2[:, 0]
    th3 = np.array([r["th3"] for r in ref])

    t2 = th2[:, 0]
    vG3 = A * np.stack([-np.sin(t2), np.cos(t2)], -1) + B / 2 * h3[:, None] * np.stack([-np.sin(th3), np.cos(th3)], -1)
    want = (
        M2 * A**2 / 4 + M2 * A**2 / 12
        + M3 * (vG3**2).sum(-1) + M3 * B**2 / 12 * h3**2
        + M4 * C**2 / 4 * h4**2 + M4 * C**2 / 12 * h4**2
    )
    np.testing.assert_allclose(Mr, want, rtol=1e-12, atol=0)


def test_unreachable_crank_angle_raises_assembly_error():
    # a rocker-rocker linkage: with the crank at pi the pins are 0.7 m apart, the links reach 0.35 m
    mech = fourbar(a=0.3, b=0.15, c=0.2, d=0.4)
    mech.assemble(np.array([0.0]), np.array([0.0, 1.5, 2.5]))  # reachable
    with pytest.raises(cl.AssemblyError) as info:
        mech.assemble(np.array([[0.0], [np.pi]]), np.array([0.0, 1.5, 2.5]))
    assert info.value.reason == "out of reach"
    assert info.value.index == 1
    assert info.value.residual > 0.1
    assert isinstance(info.value, ValueError)
    assert "out of reach" in str(info.value)

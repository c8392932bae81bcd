"""A tree of one joint: Pinocchio's closure Jacobian comes back as a vector (one velocity), not a matrix."""

import numpy as np

import closed_loop

URDF = """<robot name="one">
  <link name="world"/>
  <link name="arm"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="j" type="prismatic"><parent link="world"/><child link="arm"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0 0 0"/></joint>
</robot>
"""
# the tip slides along x on the x axis: a closure of its y and z to the world origin holds at every position
# (rank 0, both rows redundant), so j stays the independent coordinate
SIDECAR = """actuated_joints = ["j"]
gravity_m_per_s2 = [9.81, 0.0, 0.0]
[[closures]]
type = "masked"
frame_a = "tip"
frame_b = "world"
mask = [false, true, true, false, false, false]
"""


def test_one_joint_with_a_closure_loads_and_gives_the_slider_dynamics():
    mech = closed_loop.load(URDF, SIDECAR)
    assert mech.split.ni == 1 and mech.split.nc == 2
    tau, _ = mech.inverse_dynamics_independent(np.array([[0.1]]), np.array([[0.0]]), np.array([[2.0]]))
    # m a - m g along x: 1 kg * 2 m/s^2 - 1 kg * 9.81 m/s^2
    np.testing.assert_allclose(tau, [[2.0 - 9.81]], rtol=1e-12)

"""pps3-pin: the 3PPS (2R1T) parallel kinematic mechanism of Zhu et al., Machines 2023, 11, 260.

The mechanism's parameters (:mod:`.params`), the paper's closed-form model (:mod:`.kinematics`,
:mod:`.passive`, :mod:`.quasi`, :mod:`.dynamics`, :mod:`.fast_dynamics`, :mod:`.trajectory`,
:mod:`.flexure`), its Pinocchio build (:mod:`.urdf`, :mod:`.pinocchio_model`), both behind one
interface (:mod:`.models`), and forward simulation (:mod:`.simulation`). SI units throughout.
"""

__version__ = "0.1.0"

"""pps3-pin: the 3PPS (2R1T) parallel kinematic mechanism of Zhu et al., Machines 2023, 11, 260.

The mechanism's parameters (:mod:`.params`) and geometry (:mod:`.geometry`), the paper's
closed-form model (:mod:`.kinematics`, :mod:`.passive`, :mod:`.workspace`, :mod:`.quasi`,
:mod:`.dynamics` the paper's route, :mod:`.kernel` the fast path, :mod:`.trajectory`,
:mod:`.flexure`), its Pinocchio build (:mod:`.urdf`, :mod:`.pinocchio_model`), both behind one
protocol and registry (:mod:`.models`, :mod:`.closed_form`), and forward simulation of any model
(:mod:`.simulation`, :mod:`.energy`). SI units throughout.
"""

__version__ = "0.1.0"

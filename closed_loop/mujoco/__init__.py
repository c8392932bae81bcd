"""MuJoCo as an independent engine for any :mod:`closed_loop` mechanism (knows nothing of any mechanism).

:func:`build` turns a :class:`closed_loop.ClosedLoopMechanism` into a
:class:`MujocoMechanism` (:mod:`.builder`: the same tree, site-based connect/weld
closures (a masked revolute closure as two connects), joint springs and dampers, motors,
gravity), read through three frozen records (:mod:`.records`: ``compiled``, ``split``, ``numerics``);
:mod:`.coordinates` maps Pinocchio's coordinates to MuJoCo's; :mod:`.kinematics`
assembles and completes motions with MuJoCo's kinematics in the mechanism's independent
coordinates (actuated joints, free spins, floating bases); :mod:`.dynamics` gives inverse
dynamics (KKT), hard-constraint forward dynamics and the reduced mass matrix
(``*_independent`` methods for any mechanism, the actuated ones when nothing is free; every method in
Pinocchio's coordinates, the module functions in MuJoCo's); :mod:`.simulate` replays tabulated
forces with MuJoCo's soft constraints (:mod:`.settings`); :mod:`.costs` times them.
"""

from closed_loop.mujoco.coordinates import CoordinateMap
from closed_loop.mujoco.errors import MujocoAssemblyError, MujocoError
from closed_loop.mujoco.mechanism import MujocoMechanism, build
from closed_loop.mujoco.settings import DEFAULT, HARDENED, ConstraintSettings

__all__ = [
    "DEFAULT",
    "HARDENED",
    "ConstraintSettings",
    "CoordinateMap",
    "MujocoAssemblyError",
    "MujocoError",
    "MujocoMechanism",
    "build",
]

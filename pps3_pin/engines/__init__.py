"""The 3PPS engines behind one protocol: closed form, Pinocchio, MuJoCo.

- :mod:`.registry`: the lazy registry of the engines (engines of :mod:`closed_loop`'s one protocol,
  :class:`closed_loop.Engine`) and the operations every one of them declares;
- :mod:`.urdf`: the URDF tree and loop sidecar of the mechanism for given parameters;
- :mod:`.pinocchio`: the mechanism as a :mod:`closed_loop` mechanism on Pinocchio;
- :mod:`.mujoco`: the same mechanism rebuilt in MuJoCo (:mod:`closed_loop.mujoco`);
- :mod:`.simulation`: forward simulation (RK4) of any engine.
"""

"""The readers of a closed-loop mechanism from a file.

:mod:`.urdf`: a URDF tree and its TOML sidecar (closures, actuated joints, springs), and
:func:`~closed_loop.loaders.urdf.load_path` for either file kind; :mod:`.urdf_check`: every number and
the tree structure of a URDF checked before Pinocchio reads it; :mod:`.joint_rewrites`: the sidecar's
``joint_types`` (Gepetto's ``robot.yaml`` ball, universal and fixed rewrites of URDF revolutes); :mod:`.rod_balls`:
the balls of rods with a ball at each end written as swing, swing, spin hinges; :mod:`.mjcf`:
an MJCF file as MuJoCo's own compiler reads it, turned into a Pinocchio tree; :mod:`.mjcf_compile`: that compile
(what only draws removed, missing meshes, plugins); :mod:`.mjcf_couplings`: its fixed tendons, joint and tendon
equalities; :mod:`.spin_rods`, :mod:`.two_point_free`, :mod:`.followers`: the followers of rods with a ball at
each end and of free bodies held at two points; :mod:`.mimic`: URDF ``<mimic>`` joints as couplings; :mod:`.files`: the files a model reads (an MJCF file's
``<include>`` tree and assets), each checked to be a regular file before anything opens it.
"""

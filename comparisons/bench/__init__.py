"""Timings of the three engines (``pps3 bench``): closed form (numpy, compiled, C export), Pinocchio, MuJoCo."""

"""The paper's closed-form dynamics in quasi-coordinates (Eqs. 18-51).

- :mod:`.quasi`: the paper's route (J_Vi, D_i, D_7, M, C, N_G, N_K; Eqs. 18-36);
- :mod:`.dynamics`: reduction to the actuators, M~ q'' + C~ q' + N~ = tau_a (Eqs. 37-51), each term on its own;
- :mod:`.kernel`: the same Eq. 47 fused into one fast path (the maths alone: pure functions, numpy);
- :mod:`.backends`: the kernel's batched functions, on the back end chosen on first use (numpy, or compiled:
  :mod:`pps3_pin.codegen`);
- :mod:`.energy`: kinetic and potential energy; :mod:`.model`: the closed form behind the engine protocol.
"""

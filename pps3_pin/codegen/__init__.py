"""Code generation from the closed-form kernel: one traced program, several back ends.

- :mod:`.trace`: traces :mod:`pps3_pin.closed_form.kernel` into a straight-line program;
- :mod:`.extension`: writes that program as the C source of the extension :mod:`.native` (``native.c``,
  generated and committed; compiled at install by ``setup.py``, optional);
- :mod:`.c`: writes it as dependency-free C99 with the parameters baked in (``pps3 export-c``);
- :mod:`.compiled`: the compiled float entry and RK4 run (the back end itself is chosen by
  :func:`pps3_pin.closed_form.backends.select_backend`).
"""

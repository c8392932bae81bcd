r"""How an engine is simulated: one rule, read from its declared capabilities (``closed-loop simulate --model``).

An engine of :mod:`closed_loop.engines` is integrated under tabulated actuator forces by the first of

1. its own integrator in pieces, ``native_pieces(t, tau, grid, qi0, dqi0, chunk)``: consecutive
   :class:`closed_loop.simulate.States` of at most ``chunk`` rows (memory bounded; ``pinocchio``: RK4 with the
   loops assembled at every stage on the forward dynamics of the assembled tree state);
2. its own integrator in one piece, ``native_simulation(t, tau, grid, qi0, dqi0)``: the whole run as one
   :class:`~closed_loop.simulate.States` (``mujoco``: MuJoCo's soft-constraint replay, declared
   ``native_only``: never the generic RK4 on its hard-constraint dynamics, which would be another simulator);
3. the generic RK4 of :class:`closed_loop.simulate.Simulation` on its ``forward_dynamics`` (one sample per
   stage, in the independent coordinates, :func:`acceleration`): the same grid, the stages assembled by the
   mechanism and the branch check of 1, only the accelerations the engine's (``lagrange``, ``mujoco-file``,
   ``pinocchio-constraint``).

An engine that offers none of them cannot be simulated (:func:`can_simulate`). The arguments, for every
route: forces ``tau`` (n, na) N or N m tabulated at times ``t`` (n,) s and read piecewise linearly, the start
state's independent positions ``qi0`` (ni_q,) and velocities ``dqi0`` (ni,) at ``grid[0]``, and the step times
``grid`` (s). A mechanism-specific package follows the same rule for its own engines.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from closed_loop.engines.protocol import Capabilities, operation

#: rows per block of a streamed run
CHUNK_ROWS = 500


def can_simulate(capabilities: Capabilities) -> bool:
    """Whether an engine declaring ``capabilities`` can be simulated: by its own integrator, or by the generic RK4
    on its forward dynamics."""
    return "native_simulation" in capabilities or "forward_dynamics" in capabilities


def holds_whole_run(capabilities: Capabilities) -> bool:
    """Whether the engine's simulation is held in memory at once (its own integrator, not in pieces: route 2)."""
    return "native_simulation" in capabilities and "native_pieces" not in capabilities


def acceleration(engine) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """``(qi (ni_q,), dqi (ni,), tau_a (na,)) -> ddqi (ni,)``: one sample of the engine's ``forward_dynamics`` (its
    protocol's batch of one), the ``acceleration`` of :class:`closed_loop.simulate.Simulation`."""
    forward = operation(engine, "forward_dynamics")

    def one(qi: np.ndarray, dqi: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.asarray(forward(qi[None], dqi[None], np.asarray(tau, dtype=float)[None]), dtype=float)[0]

    return one


def runs(engine, mech, t, tau, grid, qi0, dqi0, chunk: int = CHUNK_ROWS) -> Iterator:
    """The run of ``engine`` (for mechanism ``mech``) by the one rule (module docstring): consecutive
    :class:`closed_loop.simulate.States`, in Pinocchio's coordinates; nothing is computed before the first block
    is asked for. A :class:`~closed_loop.engines.protocol.UndeclaredOperation` when the engine cannot be
    simulated."""
    from closed_loop import simulate as sim

    offers = engine.capabilities
    if "native_pieces" in offers:
        yield from operation(engine, "native_pieces")(t, tau, grid, qi0, dqi0, chunk)
    elif "native_simulation" in offers:
        yield operation(engine, "native_simulation")(t, tau, grid, qi0, dqi0)
    else:
        yield from sim.Simulation(mech, sim.PiecewiseLinear(t, tau), acceleration(engine)).blocks(grid, qi0, dqi0, chunk)

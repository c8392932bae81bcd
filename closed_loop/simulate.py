r"""Forward simulation in independent coordinates (fixed-step RK4) under tabulated forces.

**Integrator** (generic): the classical Runge-Kutta method of order 4 for :math:`\dot x = f(t, x)`,

.. math::
    k_1 = f(t, x),\ k_2 = f(t+\tfrac h2, x+\tfrac h2k_1),\ k_3 = f(t+\tfrac h2, x+\tfrac h2k_2),\
    k_4 = f(t+h, x+hk_3),\quad x(t+h) \approx x + \tfrac h6(k_1+2k_2+2k_3+k_4),

global error :math:`O(h^4)` for a smooth :math:`f` (:func:`rk4_step`). Forces are samples read as a
piecewise-linear function of time (:class:`PiecewiseLinear`), smooth
between two samples only: :func:`time_grid` puts a grid point on every sample time (``knots``), so
that no step straddles a kink and the order stays 4 for the interpolated forces.

**A closed-loop mechanism** (:class:`Simulation`) is integrated in its state :math:`x = (q_i, \dot q_i)`
(independent positions and velocities, :mod:`closed_loop.structure`), with

.. math::  \dot q_i = \dot q_i, \qquad \ddot q_i = [a(q, G\dot q_i, \tau_a)]_i ,

:math:`a` the forward dynamics of :mod:`closed_loop.dynamics` at the configuration :math:`q` assembled at
:math:`q_i` (:mod:`closed_loop.assembly`, at every stage). Position increments are taken on the
configuration manifold, as MuJoCo's RK4 does: a stage position is
:math:`q_0 \oplus c\,h\,v` (``pin.integrate`` of the independent joints; a sum for 1-dof joints, the
exponential map of a floating base) and the step's :math:`q_0 \oplus \tfrac h6 \sum b_k v_k`. Each
assembly starts from the step's first configuration moved by :math:`G \delta q_i` (first order,
continuation) and must land on the reference configuration's assembly branch (the sign of
:math:`\det [S_i; -J]`); a stage that cannot be assembled, is singular or is on another branch ends
the run (:class:`SimulationError`, the rows before it kept). The accelerations are the mechanism's own forward
dynamics at each stage's assembled tree state, or those of any engine of :mod:`closed_loop.engines` with a
``forward_dynamics`` (:mod:`closed_loop.engines.simulation`, ``closed-loop simulate --model NAME``): the same grid, stages
and branch either way. :meth:`Simulation.blocks` gives a run as consecutive :class:`States`.

**Energy** :math:`E = T + U_g + U_s` (J): kinetic :math:`\tfrac12 v^T M v` (armature included), gravity
(``pin.computePotentialEnergy``) and joint springs :math:`\tfrac12\sum k (q - q_0)^2`; with no
actuator force and no damping it is conserved, which checks the integration (:func:`energy_drift`).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Iterator
from typing import NamedTuple

import numpy as np

from closed_loop.errors import ClosedLoopError, shown

_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)  # RK4 weights
_MERGE = 1e-9  #: a knot closer than this fraction of a step to a grid point replaces it


class SimulationError(ClosedLoopError):
    """The motion left the reachable set (or the closures became singular) at time ``t`` (s)."""

    def __init__(self, message: str, t: float):
        super().__init__(message)
        self.t = t


# ------------------------------------------------------------------ generic integrator
class PiecewiseLinear:
    """Samples ``values`` (n, m) at increasing times ``t`` (n,) s read as a piecewise-linear function (outside
    ``[t[0], t[-1]]``, reached only by rounding, the end segments continued); called with one time (a float)
    gives (m,), with times (k,) gives (k, m).

    ``error`` (class attribute) is the exception type raised on bad samples."""

    error: type[Exception] = ClosedLoopError

    def __init__(self, t: np.ndarray, values: np.ndarray):
        t = np.asarray(t, dtype=float)
        values = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.size < 2 or values.shape[:1] != t.shape:
            raise self.error(f"need at least 2 samples of matching length, got t {t.shape}, values {values.shape}")
        if not np.all(np.diff(t) > 0.0):
            i = int(np.argmax(~(np.diff(t) > 0.0)))
            raise self.error(f"sample times must increase strictly: t[{i + 1}] = {shown(t[i + 1])} <= t[{i}] = {shown(t[i])}")
        self.t, self.values = t, values
        self._times = t.tolist()
        self.slopes = np.diff(values, axis=0) / np.diff(t).reshape((-1,) + (1,) * (values.ndim - 1))

    def __call__(self, t):
        if np.ndim(t) == 0:
            i = min(max(bisect.bisect_right(self._times, t) - 1, 0), len(self._times) - 2)
            return self.values[i] + (t - self._times[i]) * self.slopes[i]
        s = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.t, s, side="right") - 1, 0, self.t.size - 2)
        return self.values[i] + (s - self.t[i]).reshape(s.shape + (1,) * (self.values.ndim - 1)) * self.slopes[i]


def step_count(t0: float, t1: float, step: float, error: type[Exception] = ClosedLoopError) -> int:
    """The number of steps of ``step`` s from ``t0`` to ``t1`` (the last one possibly shorter); checked."""
    if not (math.isfinite(step) and step > 0.0):
        raise error(f"the step must be a positive number of seconds, got {shown(step)}")
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise error(f"the end time must come after the start time, got {shown(t0)} .. {shown(t1)} s")
    return max(1, math.ceil((t1 - t0) / step - _MERGE))


def time_grid(t0: float, t1: float, step: float, knots: np.ndarray | None = None,
              error: type[Exception] = ClosedLoopError) -> np.ndarray:
    """``t0, t0 + h, ...`` up to ``t1`` (included; the last step shorter if ``h`` does not divide the span), s,
    with every time of ``knots`` inside ``(t0, t1)`` added (a knot within ``1e-9 h`` of a grid point
    replaces it), so that a step never straddles one."""
    n = step_count(t0, t1, step, error)
    grid = t0 + step * np.arange(n + 1)
    grid[-1] = t1
    if knots is None:
        return grid
    k = np.asarray(knots, dtype=float)
    k = k[(k > t0) & (k < t1)]
    if not k.size:
        return grid
    near = np.clip(np.rint((k - t0) / step).astype(int), 0, n)
    close = np.abs(grid[near] - k) <= _MERGE * step
    grid[near[close & (near > 0) & (near < n)]] = k[close & (near > 0) & (near < n)]
    return np.union1d(grid, k[~close])


def rk4_step(f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of order 4 for ``dx/dt = f(t, x)`` (module docstring)."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


# ------------------------------------------------------------------ a closed-loop mechanism
class State(NamedTuple):
    """One state of a run: time t (s), assembled configuration q (nq,), velocity v = G dqi (nv,),
    independent positions qi (ni_q,) and velocities dqi (ni,), and the assembly (``closed_loop.Assembled``)."""

    t: float
    q: np.ndarray
    v: np.ndarray
    qi: np.ndarray
    dqi: np.ndarray
    assembled: object


class Simulation:
    r"""RK4 of a :class:`~closed_loop.ClosedLoopMechanism` in independent coordinates (module docstring).

    ``forces(t)`` gives the actuator forces (na,) (N or N m) at time ``t`` (s). ``acceleration``: where the
    independent accelerations come from, ``acceleration(qi (ni_q,), dqi (ni,), tau_a (na,)) -> ddqi (ni,)``
    at every stage (e.g. an engine's ``forward_dynamics`` for one sample, :func:`closed_loop.engines.simulation.acceleration`); default
    the mechanism's own forward dynamics at the stage's assembled tree state
    (:meth:`~closed_loop.ClosedLoopMechanism.forward_dynamics_tree`). The stages are assembled by the
    mechanism either way, so two accelerations integrate on the same grid, stages and branch."""

    def __init__(self, mech, forces: Callable[[float], np.ndarray],
                 acceleration: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None):
        import pinocchio as pin

        self.mech, self.forces, self._engine_acceleration = mech, forces, acceleration
        self._integrate, self._model = pin.integrate, mech.physics.model
        self._branch = mech.reference_tangent()[2]
        self._tangent_map = pin.tangentMap
        self._euclidean = mech.split.euclidean_independent
        model = mech.physics.model
        slots = {}  # independent position slot of each unbounded revolute's angle: its cos index in q
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if joint.nq == 2 and joint.nv == 1 and joint.idx_v in set(mech.split.ind_v.tolist()):
                slots[int(np.flatnonzero(mech.split.ind_q == joint.idx_q)[0])] = joint.idx_q
        self._angles = tuple(slots.items())

    def start(self, t: float, qi: np.ndarray, dqi: np.ndarray) -> State:
        """The assembled start state at time ``t`` from independent positions (ni_q,) and velocities (ni,)."""
        mech = self.mech
        qi, dqi = np.asarray(qi, dtype=float), np.asarray(dqi, dtype=float)
        if qi.shape != (mech.split.ind_q.size,) or dqi.shape != (mech.split.ni,) or not (np.isfinite(qi).all() and np.isfinite(dqi).all()):
            raise ClosedLoopError(f"the start state must be {mech.split.ind_q.size} finite positions and {mech.split.ni} finite "
                                  f"velocities, got {qi.size} and {dqi.size} values")
        from closed_loop.assembly import iterate

        try:
            s = next(iterate(mech, qi[None], (1,), None))  # from the reference, on its branch
        except ClosedLoopError as exc:
            raise ClosedLoopError(f"the start state: {_strip(exc)}") from None
        return State(float(t), s.q, s.G.dot(dqi), mech.independent_positions(s.q), dqi.copy(), s)

    def _rates(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Time derivative (ni_q,) of the independent positions at ``q`` moving with ``v`` (nv,): the
        velocity of a 1-dof joint, the tangent map (``pin.tangentMap``) of a floating base's position and
        quaternion, the angle rate of an unbounded revolute."""
        if self._euclidean:
            return v[self.mech.split.ind_v]
        rates = self._tangent_map(self._model, q).dot(v)
        out = rates[self.mech.split.ind_q]
        for slot, iq in self._angles:  # d/dt atan2(s, c) on the unit circle
            out[slot] = q[iq] * rates[iq + 1] - q[iq + 1] * rates[iq]
        return out

    def _assemble(self, x: State, start_dv: np.ndarray, qi: np.ndarray, t: float):
        """The configuration at independent positions ``qi`` on the reference branch, assembled from
        ``x.q`` moved by ``start_dv`` (nv,) (first-order continuation)."""
        start = self._integrate(self._model, x.q, start_dv)
        try:
            s = self.mech.assemble_from(qi, start)
        except ClosedLoopError as exc:
            raise SimulationError(f"the motion left the reachable set at t = {t:.9g} s: {_strip(exc)}", t) from None
        if s.factor.sign != self._branch:
            raise SimulationError(f"the motion left the reference configuration's assembly branch at t = {t:.9g} s "
                                  "(it crossed a singular configuration)", t)
        return s

    def _acceleration(self, q: np.ndarray, v: np.ndarray, dqi: np.ndarray, t: float) -> np.ndarray:
        """The independent accelerations (ni,) at the stage (assembled ``q``, ``v`` = G ``dqi``) under the forces at
        time ``t``."""
        if self._engine_acceleration is not None:
            qi = self.mech.independent_positions(q)
            return np.asarray(self._engine_acceleration(qi, dqi, self.forces(t)), dtype=float)
        return self.mech.forward_dynamics_tree(q, v, self.forces(t))[0][self.mech.split.ind_v]

    def step(self, x: State, t1: float) -> State:
        """The state at ``t1`` after one RK4 step from ``x`` (module docstring)."""
        h, t0 = t1 - x.t, x.t
        vs, rates = [x.v], [self._rates(x.q, x.v)]
        accs = [self._acceleration(x.q, x.v, x.dqi, t0)]
        for c in (0.5, 0.5, 1.0):
            tc = t0 + c * h
            s = self._assemble(x, (c * h) * vs[-1], x.qi + (c * h) * rates[-1], tc)
            w = x.dqi + (c * h) * accs[-1]
            v = s.G.dot(w)
            vs.append(v)
            rates.append(self._rates(s.q, v))
            accs.append(self._acceleration(s.q, v, w, tc))
        s = self._assemble(x, h * sum(b * v for b, v in zip(_B, vs)), x.qi + h * sum(b * r for b, r in zip(_B, rates)), t1)
        dqi = x.dqi + h * sum(b * a for b, a in zip(_B, accs))
        return State(float(t1), s.q, s.G.dot(dqi), self.mech.independent_positions(s.q), dqi, s)

    def run(self, x0: State, grid: np.ndarray) -> Iterator[State]:
        """The states at every time of ``grid`` (s, from ``x0.t``), ``x0`` first; a :class:`SimulationError`
        after the last state reached when the motion leaves the reachable set."""
        x = x0
        yield x
        for t in grid[1:]:
            x = self.step(x, float(t))
            if not (np.isfinite(x.qi).all() and np.isfinite(x.dqi).all()):
                raise SimulationError(f"the motion is not finite at t = {t:.9g} s (forces or velocities too large?)",
                                      float(t))
            yield x

    def blocks(self, grid: np.ndarray, qi0: np.ndarray, dqi0: np.ndarray, chunk: int = 500) -> Iterator[States]:
        """The run from the start state (independent positions ``qi0`` (ni_q,), velocities ``dqi0`` (ni,)) at
        ``grid[0]`` over ``grid`` (s), as consecutive :class:`States` of at most ``chunk`` rows (memory does not
        grow with the run); where the motion leaves the reachable set, the rows before it, then the
        :class:`SimulationError`."""
        mech, rows = self.mech, []

        def block() -> States:
            residuals = []
            for x in rows:
                e = mech.closure_residual(x.q)[0]
                residuals.append(float(np.abs(e).max()) if e.size else 0.0)
            return States(*(np.array([getattr(x, f) for x in rows]) for f in ("t", "qi", "dqi", "q", "v")),
                          np.array(residuals))

        try:
            for x in self.run(self.start(float(grid[0]), qi0, dqi0), grid):
                rows.append(x)
                if len(rows) == chunk:
                    yield block()
                    rows = []
        except SimulationError:
            if rows:  # the rows before the failure, then the failure
                yield block()
            raise
        if rows:
            yield block()


class States(NamedTuple):
    """Consecutive states of a run, one row each, in the mechanism's (Pinocchio's) coordinates: times ``t`` (k,)
    s; independent positions ``qi`` (k, ni_q) (m or rad) and velocities ``dqi`` (k, ni) (m/s or rad/s); the tree's
    configurations ``q`` (k, nq) and velocities ``v`` (k, nv); ``closure_residual`` (k,): the largest closure
    residual (m or rad) of the simulator's own closure rows at each state."""

    t: np.ndarray
    qi: np.ndarray
    dqi: np.ndarray
    q: np.ndarray
    v: np.ndarray
    closure_residual: np.ndarray


def energy(
mech, q: np.ndarray, v: np.ndarray) -> float:
    r"""Mechanical energy :math:`T + U_g + U_s` (J) of one state: ``q`` (nq,), ``v`` (nv,); :math:`T` as
    :func:`kinetic_energy`."""
    import pinocchio as pin

    T = kinetic_energy(mech, q, v)
    U = pin.computePotentialEnergy(mech.physics.model, mech.physics.data, q)
    s = mech.physics.springs
    Us = 0.5 * float(np.sum(s.stiffness * (q[s.idx_q] - s.rest) ** 2)) if s.idx_q.size else 0.0
    if s.tendons:  # fixed tendons' springs, 1/2 k (L - L_s)^2
        from closed_loop.tendons import tendon_energy

        Us += float(tendon_energy(mech.physics.model, s.tendons, q))
    return float(T + U + Us)


def kinetic_energy(mech, q: np.ndarray, v: np.ndarray) -> float:
    r"""Kinetic energy :math:`\tfrac12 v^T M(q) v` (J) of one state, with the mass matrix every engine uses
    (``pin.crba``: the armature on the diagonal of every joint type; Pinocchio 4.1's ``computeKineticEnergy``
    leaves it out on unaligned revolute joints)."""
    import pinocchio as pin

    M = pin.crba(mech.physics.model, mech.physics.data, q)
    upper = np.triu(M)  # crba fills the upper triangle
    return 0.5 * float(v @ (upper + np.triu(upper, 1).T) @ v)


def _strip(exc: Exception) -> str:
    text = str(exc)
    return text.split(": ", 1)[1] if text.startswith("sample ") else text

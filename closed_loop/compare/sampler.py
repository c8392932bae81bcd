r"""Workspace samples of any closed-loop mechanism, in its independent coordinates.

Around the assembled reference configuration :math:`q_{ref}` with independent positions
:math:`q_{i,ref}`, a candidate moves every independent velocity coordinate by
:math:`\delta_j \sim U(-s, s)` (``span`` s, m or rad):
:math:`q = q_{ref} \oplus S_i^T \delta` (``pin.integrate``: a floating base turns by a rotation
vector of at most s rad in each component; a ball inside a loop moves by s only along its free
directions, e.g. a rod's spin, and by :data:`BLOCK_SPAN` s along the others, see
:func:`block_directions`), and a 1-dof coordinate is clipped to its joint limits
(URDF ``<limit>``, MJCF ``range``, when finite), widened to include the reference's own value where the
assembled reference lies outside them (Gepetto's Talos closes its leg loops with a shin joint below its
URDF range: clipping to the range would put every sample out of reach). Each candidate is then assembled on its own from
the reference, on the reference's branch (:mod:`closed_loop.assembly`: prediction along the
tangent, continuation in small steps when needed). A candidate is *rejected*, and counted by
reason, when it cannot be assembled (out of reach, another branch) or when the closure system
there is near-singular (reciprocal condition number below ``rcond_min``: the dynamics would be
ill-conditioned, not a fair test of agreement), or when its way from the reference passes near a
singular closure (:func:`_path_rejection`: a coordinate moving :data:`GAIN_MAX` times faster with the
independent ones than at the reference, or a walk in short steps that ends in another assembly mode
than the direct assembly: there "the reference's branch" is not defined to rounding). Velocities and accelerations are uniform in
:math:`\pm V`, :math:`\pm A` per independent coordinate.

Deterministic for a seed (one ``numpy.random.default_rng(seed)`` stream, drawn in fixed rounds);
bounded work: at most ``max_rounds`` rounds of ``n`` candidates; when none is accepted, a
:class:`~closed_loop.errors.ClosedLoopError` in one line.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from closed_loop.errors import AssemblyError, ClosedLoopError, shown

#: closure systems whose reciprocal condition number is below this are near-singular: rejected
RCOND_MIN = 1e-7

#: a sample is rejected where, on its way from the reference, a coordinate moves this many times faster with the
#: independent ones than at the reference (the tangent gain :func:`gain`; near a singular closure it grows without bound)
GAIN_MAX = 10.0

#: the largest step (m or rad, any independent coordinate) of that way from the reference
PATH_STEP = 0.02

#: the span of a multi-dof joint inside the mechanism (a ball, not a floating base), as a fraction of ``span``
BLOCK_SPAN = 0.02


@dataclass(frozen=True)
class Samples:
    """Accepted samples: positions (n, ni_q), velocities and accelerations (n, ni); rejections by reason."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    rejected: dict[str, int] = field(default_factory=dict)
    tau: np.ndarray | None = None  #: actuator forces (n, na) for forward dynamics, if given (else the first engine's)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def __getitem__(self, index) -> Samples:
        tau = None if self.tau is None else self.tau[index]
        return Samples(self.q[index], self.dq[index], self.ddq[index], self.rejected, tau)

    @property
    def n_rejected(self) -> int:
        return int(sum(self.rejected.values()))


def limits(mech) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) (ni_q,) bounds of the independent positions: finite joint limits of 1-dof joints, else inf."""
    lo, hi = np.full(mech.split.ind_q.size, -np.inf), np.full(mech.split.ind_q.size, np.inf)
    model = mech.physics.model
    one_dof = {model.joints[j].idx_q for j in range(1, model.njoints) if model.joints[j].nq == 1}
    for slot, iq in enumerate(mech.split.ind_q):
        if int(iq) in one_dof:
            a, b = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            if np.isfinite(a) and np.isfinite(b) and a < b and max(abs(a), abs(b)) < 1e300:
                lo[slot], hi[slot] = a, b
    return lo, hi


def block_directions(mech) -> np.ndarray | None:
    r"""(ni, ni) the map :math:`D` from a draw :math:`u \sim U(-s, s)^{n_i}` to the independent step
    :math:`\delta = D u` (m or rad), None for the identity: each coordinate as drawn, except in the block
    :math:`B` of a multi-dof joint inside the mechanism (a ball, not a free flyer). There, with :math:`G_{dB}` the dependent rows of
    the tangent basis :math:`G` at the reference and :math:`G_{dB} = U \Sigma V^T`, the block moves by
    :math:`V W V^T u_B`: fully along the *free* directions (:math:`\sigma \le 10^{-9} \|G\|`, e.g. the
    spin of a rod, which moves nothing else), :math:`W` = :data:`BLOCK_SPAN` along the others (swinging a
    rod swings its whole loop, whose reach is small)."""
    D = np.eye(mech.split.ni)
    model = mech.physics.model
    blocks = [np.flatnonzero(np.isin(mech.split.ind_v, np.arange(jm.idx_v, jm.idx_v + jm.nv)))
              for jm in (model.joints[j] for j in range(1, model.njoints))
              if jm.nv > 1 and jm.shortname() != "JointModelFreeFlyer"]
    blocks = [c for c in blocks if c.size]
    dep = np.setdiff1d(np.arange(mech.split.nv), mech.split.ind_v)
    if not blocks or not mech.split.nc or not dep.size:
        return None
    G = mech.tangent_basis(mech.q_reference)
    tol = 1e-9 * max(1.0, float(np.abs(G).max()))
    for c in blocks:
        _, sv, vt = np.linalg.svd(G[np.ix_(dep, c)], full_matrices=True)
        sigma = np.zeros(c.size)
        sigma[: sv.size] = sv
        w = np.where(sigma <= tol, 1.0, BLOCK_SPAN)
        D[np.ix_(c, c)] = vt.T @ np.diag(w) @ vt
    return D


def _check(name: str, value: float) -> float:
    value = float(value)
    if not (np.isfinite(value) and value >= 0):
        raise ClosedLoopError(f"{name} must be a finite number >= 0, got {shown(value)}")
    return value


def sample(mech, n: int, seed: int = 0, span: float = 0.3, velocity: float = 1.0, acceleration: float = 5.0,
           rcond_min: float = RCOND_MIN, max_rounds: int = 4) -> Samples:
    """``n`` accepted workspace samples of ``mech`` (fewer if the rounds run out; see the module docstring)."""
    if int(n) != n or n < 1:
        raise ClosedLoopError(f"the number of samples must be a positive integer, got {shown(n)}")
    span, velocity, acceleration = (_check(k, v) for k, v in
                                    (("span", span), ("velocity", velocity), ("acceleration", acceleration)))
    import pinocchio as pin  # lazy: the harnesses import this module without needing it

    n, ni = int(n), mech.split.ni
    rng = np.random.default_rng(seed)
    lo, hi = limits(mech)
    blocks = block_directions(mech)
    q_ref = mech.q_reference
    qi_ref = mech.independent_positions(q_ref)
    lo, hi = np.minimum(lo, qi_ref), np.maximum(hi, qi_ref)  # the reference itself is always in range
    accepted_q, accepted_dq, accepted_ddq = [], [], []
    rejected: dict[str, int] = {}
    for _ in range(max_rounds):
        step = rng.uniform(-span, span, (n, ni))
        step = step if blocks is None else step @ blocks.T
        dq = rng.uniform(-velocity, velocity, (n, ni))
        ddq = rng.uniform(-acceleration, acceleration, (n, ni))
        for k in range(n):
            if len(accepted_q) == n:
                break
            dv = np.zeros(mech.split.nv)
            dv[mech.split.ind_v] = step[k]
            qi = np.clip(mech.independent_positions(pin.integrate(mech.physics.model, q_ref, dv)), lo, hi)
            reason = _rejection(mech, qi, rcond_min, _way(mech, q_ref, dv, qi, lo, hi))
            if reason is None:
                accepted_q.append(qi), accepted_dq.append(dq[k]), accepted_ddq.append(ddq[k])
            else:
                rejected[reason] = rejected.get(reason, 0) + 1
        if len(accepted_q) == n:
            break
    if not accepted_q:
        tried = ", ".join(f"{v} {k}" for k, v in sorted(rejected.items()))
        raise ClosedLoopError(f"no sample is reachable within +-{span:g} m or rad of the reference configuration "
                              f"({tried}); try a smaller --span")
    k = len(accepted_q)  # shapes given in full: ni may be 0 (a structure that cannot move)
    return Samples(np.array(accepted_q).reshape(k, mech.split.ind_q.size), np.array(accepted_dq).reshape(k, ni),
                   np.array(accepted_ddq).reshape(k, ni), rejected)


def _way(mech, q_ref: np.ndarray, dv: np.ndarray, qi: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    r"""Independent coordinates (m, ni_q) from the reference to the sample ``qi``: :math:`q_{ref} \oplus t\,\delta v`
    at m equal steps of :math:`t` (clipped to the limits as the sample is), at most :data:`PATH_STEP` each, the
    last row ``qi`` itself."""
    import pinocchio as pin

    m = max(2, int(np.ceil(float(np.abs(dv).max(initial=0.0)) / PATH_STEP)))
    way = [np.clip(mech.independent_positions(pin.integrate(mech.physics.model, q_ref, dv * (j / m))), lo, hi)
           for j in range(1, m)]
    return np.array([*way, qi]).reshape(m, qi.size)


def _rejection(mech, qi: np.ndarray, rcond_min: float, path: np.ndarray) -> str | None:
    """None when ``qi`` assembles on the reference's branch with a well-conditioned closure system, and the way
    to it from the reference (``path``, (m, ni_q), ending at ``qi``) stays away from singular closures
    (:func:`_path_rejection`); else the reason."""
    try:
        q = mech.assemble_independent(qi[None, :])[0]
    except AssemblyError as exc:
        return {"singular": "near-singular", "branch": "other branch"}.get(exc.reason, "out of reach")
    if mech.split.nc:
        system = mech.split.layout.system(mech.physics.stack.position_kept(q)[1])
        if system.singular(rcond_min):
            return "near-singular"
        return _path_rejection(mech, q, path)
    return None


def gain(mech, q: np.ndarray) -> float:
    r"""The largest rate :math:`\max|G|` (m or rad per m or rad) at which a coordinate moves with the
    independent ones, at the assembled configuration ``q``: it grows without bound near a singular closure."""
    G = mech.split.layout.system(mech.physics.stack.position_step(q)[1]).G  # a gain: the frozen-basis rows will do
    return float(np.abs(G).max(initial=0.0))


def _path_rejection(mech, q: np.ndarray, path: np.ndarray) -> str | None:
    r"""Why the way from the reference to the assembled sample ``q`` disqualifies it, or None.

    ``path`` (m, ni_q) are the independent coordinates along the way (steps of at most :data:`PATH_STEP`),
    assembled one after the other from the reference, each from the last. The sample is rejected
    ("near a singularity on the way") when at some point of it the gain :func:`gain` exceeds
    :data:`GAIN_MAX` times the reference's (or than 1, when that is larger), or when the end of that walk is
    not ``q`` (to 1e-6 m or rad): there two assembly modes nearly meet, the branch of the reference is not
    defined to rounding, and two correct engines may close the loops in different modes (or agree only to
    the conditioning)."""
    import pinocchio as pin

    limit = GAIN_MAX * max(1.0, float(np.abs(mech.reference_tangent()[1]).max(initial=0.0)))
    try:  # each point from the last (a batch would reach each from the reference on its own)
        walk, q_at = [], mech.q_reference
        for qi in path:
            q_at = mech.assemble_from(qi, q_at).q
            walk.append(q_at)
    except AssemblyError:
        return "near a singularity on the way"
    if np.abs(pin.difference(mech.physics.model, q, walk[-1])).max(initial=0.0) > 1e-6 or any(gain(mech, x) > limit for x in walk):
        return "near a singularity on the way"
    return None

"""The 3PPS's engines: closed_loop's one protocol, one lazy registry, one simulator for any model; the kernel's
scalar contract."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pps3_pin.closed_form import backends, kernel
from pps3_pin.engines import registry as models
from pps3_pin.closed_form.model import ClosedFormModel
from pps3_pin.errors import InputError
from closed_loop import Capabilities, EngineEntry, UndeclaredOperation, operation
from closed_loop import Engine
from pps3_pin.engines.registry import MODEL_NAMES, MODELS, OPERATIONS, get_model
from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, simulate
from pps3_pin.mechanism.trajectory import paper_trajectory


def test_registry_is_lazy_and_every_entry_is_an_engine_of_the_one_protocol(params):
    assert MODEL_NAMES == tuple(MODELS) == ("closed-form", "pinocchio", "mujoco")
    assert all(isinstance(v.factory, str) and v.factory.count(":") == 1 for v in MODELS.values())
    for name in MODEL_NAMES:
        model = get_model(name, params)
        assert isinstance(model, Engine) and model.name == name and model.params is params
    with pytest.raises(InputError, match="unknown model 'adams' \\(choose from closed-form, pinocchio, mujoco\\)"):
        get_model("adams", params)


def test_a_third_engine_is_one_registry_line(params, monkeypatch):
    monkeypatch.setitem(models.MODELS, "copy", EngineEntry("pps3_pin.closed_form.model:ClosedFormModel"))
    assert isinstance(get_model("copy", params), ClosedFormModel)


def test_every_engine_declares_what_it_offers_beyond_the_protocol():
    declared = {
        "closed-form": Capabilities(*OPERATIONS, "scalar_stage_dynamics", "native_simulation", "native_pieces"),
        "pinocchio": Capabilities(*OPERATIONS, "stage_dynamics", "outputs"),
        "mujoco": Capabilities(*OPERATIONS, "native_simulation", native_only=True),
    }
    for name in MODEL_NAMES:
        cls = models.model_class(name)
        assert cls.capabilities == declared[name], name
        for hook in ("stage_dynamics", "scalar_stage_dynamics", "outputs", "native_simulation", "native_pieces"):
            assert (hook in cls.capabilities) == callable(getattr(cls, hook, None)), (name, hook)
        assert all(callable(getattr(cls, op, None)) for op in cls.capabilities.names()), name  # declared: offered
    with pytest.raises(dataclasses.FrozenInstanceError):
        declared["mujoco"].native_only = False
    with pytest.raises(ValueError, match="natively only must offer native_simulation"):
        Capabilities(native_only=True)
    with pytest.raises(ValueError, match="runs in pieces must offer native_simulation"):
        Capabilities("native_pieces")
    with pytest.raises(TypeError, match="declared by operation name"):
        Capabilities(True, True)  # no positional booleans


def test_an_undeclared_operation_is_one_error_whatever_the_engine(params):
    for name in MODEL_NAMES:
        model = get_model(name, params)
        with pytest.raises(UndeclaredOperation, match=f"engine {name} does not declare dependent_positions"):
            operation(model, "dependent_positions")
    assert operation(get_model("closed-form", params), "mass_matrix").__self__.name == "closed-form"


class ProtocolOnly:
    """The closed form seen only through the protocol (no stage hooks): the simulator's generic path."""

    capabilities = Capabilities(*OPERATIONS)

    def __init__(self, params):
        self._m = ClosedFormModel(params)
        self.name, self.params = "protocol-only", params

    def __getattr__(self, attr):
        if attr in ("stage_dynamics", "scalar_stage_dynamics", "outputs", "native_simulation"):
            raise AttributeError(attr)
        return getattr(self._m, attr)


def test_one_simulator_for_any_model(params):
    tr = paper_trajectory(params, duration=0.2, step=1e-3)
    forces = PiecewiseLinear(tr.t, backends.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params))
    fast = simulate(Simulator(get_model("closed-form", params)), tr.qa[0], tr.dqa[0], forces, 0.0, 0.2, 2e-3)
    generic = simulate(Simulator(ProtocolOnly(params)), tr.qa[0], tr.dqa[0], forces, 0.0, 0.2, 2e-3)
    assert generic.model == "protocol-only" and generic.closure_position is None
    np.testing.assert_allclose(generic.qa, fast.qa, rtol=0, atol=1e-15)
    np.testing.assert_allclose(generic.dqa, fast.dqa, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.qa, tr.qa[::2], rtol=0, atol=1e-9)  # and it is the trajectory
    pin = simulate(Simulator(get_model("pinocchio", params)), tr.qa[0], tr.dqa[0], forces, 0.0, 0.2, 2e-3)
    np.testing.assert_allclose(pin.qa, fast.qa, rtol=0, atol=1e-12)
    assert pin.closure_position.max() < 1e-14


class Strict:
    """A number that refuses every value-dependent operation: what a symbolic code generator feeds the kernel."""

    def __init__(self, x):
        self.x = float(x)

    def _op(self, other, f):
        return Strict(f(self.x, other.x if isinstance(other, Strict) else float(other)))

    def __add__(self, o):
        return self._op(o, lambda a, b: a + b)

    def __radd__(self, o):
        return self._op(o, lambda a, b: b + a)

    def __sub__(self, o):
        return self._op(o, lambda a, b: a - b)

    def __rsub__(self, o):
        return self._op(o, lambda a, b: b - a)

    def __mul__(self, o):
        return self._op(o, lambda a, b: a * b)

    def __rmul__(self, o):
        return self._op(o, lambda a, b: b * a)

    def __truediv__(self, o):
        return self._op(o, lambda a, b: a / b)

    def __rtruediv__(self, o):
        return self._op(o, lambda a, b: b / a)

    def __neg__(self):
        return Strict(-self.x)

    def _refuse(self, *args):
        raise TypeError("value-dependent operation in the kernel")

    __bool__ = __lt__ = __le__ = __gt__ = __ge__ = __abs__ = __float__ = __pow__ = __rpow__ = _refuse


def test_scalar_entry_points_use_only_arithmetic_and_the_given_sqrt(params, other_params, samples):
    qa, dqa, ddqa = samples
    sqrt = lambda s: Strict(math.sqrt(s.x))  # noqa: E731
    for p in (params, other_params):
        K = kernel.constants(p)
        assert all(isinstance(v, (float, tuple)) for v in K)
        q, v, a = [list(map(Strict, x)) for x in (qa[7], dqa[7], ddqa[7])]
        tau = [t.x for t in kernel.inverse_dynamics_scalar(K, *q, *v, *a, sqrt)]
        np.testing.assert_allclose(tau, backends.inverse_dynamics(qa[7], dqa[7], ddqa[7], p), rtol=0, atol=0)
        M = [m.x for m in kernel.mass_matrix_scalar(K, *q, sqrt)]
        np.testing.assert_allclose(np.reshape(M, (3, 3)), backends.mass_matrix(qa[7], p), rtol=0, atol=0)
        acc = [x.x for x in kernel.forward_dynamics_scalar(K, *q, *v, *map(Strict, tau), sqrt)]
        np.testing.assert_allclose(acc, ddqa[7], rtol=0, atol=1e-11)


def test_force_terms_switch_parts_of_the_kernel_on_and_off(params, samples):
    qa, dqa, ddqa = samples
    parts = backends.force_terms(qa, dqa, ddqa, params)
    zero = np.zeros_like(qa)
    at_rest = backends.inverse_dynamics(qa, zero, zero, params)
    np.testing.assert_allclose(parts.gravity + parts.stiffness, at_rest, rtol=0, atol=1e-13)
    no_gravity = params.replace(gravity=np.zeros(3))
    np.testing.assert_allclose(parts.stiffness, backends.inverse_dynamics(qa, zero, zero, no_gravity), rtol=0, atol=0)
    np.testing.assert_allclose(parts.total, backends.inverse_dynamics(qa, dqa, ddqa, params), rtol=0, atol=1e-12)

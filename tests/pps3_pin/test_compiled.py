"""The compiled kernel (the C extension built from the kernel's trace) gives the numpy kernel's numbers."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from comparisons.crosscheck.samplers import standard_set
from pps3_pin.closed_form import dynamics
from pps3_pin.closed_form import backends as B
from pps3_pin.closed_form import kernel as F
from pps3_pin.codegen import compiled, extension
from pps3_pin.codegen import trace as codegen

compiled_only = pytest.mark.skipif(not compiled.available(), reason=f"compiled path not in use: {compiled.status()}")


@pytest.fixture(scope="module")
def other(params):
    return params.replace(
        r=0.07, m_active=np.array([1.0, 1.1, 1.2]), m_passive=np.array([0.1, 0.2, 0.3]),
        com_platform=np.array([0.001, -0.002, 0.05]), gravity=np.array([1.0, -2.0, 9.0]),
        stiffness=np.array([5e3, 1e4, 2e4]),
        inertia_platform=np.array([[7e-3, 1e-4, -2e-4], [1e-4, 6e-3, 3e-4], [-2e-4, 3e-4, 4e-3]]),
    )


@pytest.fixture(scope="module")
def workspace(params):
    s = standard_set(params, n_uniform=3000, seed=7)
    tau = _numpy(B.inverse_dynamics, s.qa, s.dqa, s.ddqa, params)
    return s.qa, s.dqa, s.ddqa, tau


def _numpy(fn, *args):
    """The numpy kernel alone (the numpy back end selected for the call)."""
    with B.using_backend("numpy"):
        return fn(*args)


def _native():
    from pps3_pin.codegen import native

    return native


def test_generated_source_is_current():
    path = Path(extension.__file__).with_name("native.c")
    assert path.read_text(encoding="utf-8") == extension.extension_source(), (
        f"run: python -m pps3_pin.codegen.extension > {path} (then rebuild: pip install -e .)"
    )


def test_flat_constants_follow_the_traced_order(params, other):
    for p in (params, other):
        K = F.constants(p)
        k = F.flat_constants(K)
        assert k.tolist() == codegen.flatten_constants(K) and not k.flags.writeable
        _, flat = codegen.symbolic_constants(codegen.Graph(), K)
        assert flat == k.tolist() and B.prepared(p)[0] == K and B.prepared(p)[1].tolist() == flat
    if compiled.available():
        assert _native().N_CONSTANTS == len(F.flat_constants(F.constants(params)))


@compiled_only
@pytest.mark.parametrize("which", ["paper", "other"])
def test_compiled_equals_numpy_kernel_bitwise(params, other, workspace, which):
    p = params if which == "paper" else other
    qa, dqa, ddqa, tau = workspace
    ref_id = _numpy(B.inverse_dynamics, qa, dqa, ddqa, p)
    ref_fd = _numpy(B.forward_dynamics, qa, dqa, tau, p)
    ref_m = _numpy(B.mass_matrix, qa, p)
    assert len(qa) > 3000 and np.isfinite(ref_fd).all()
    np.testing.assert_array_equal(B.inverse_dynamics(qa, dqa, ddqa, p), ref_id)
    np.testing.assert_array_equal(B.forward_dynamics(qa, dqa, tau, p), ref_fd)
    np.testing.assert_array_equal(B.mass_matrix(qa, p), ref_m)
    f = compiled.scalar_forward_dynamics(p)
    for i in range(0, len(qa), 53):  # single samples: the (3,) entry points and the float entry
        np.testing.assert_array_equal(B.inverse_dynamics(qa[i], dqa[i], ddqa[i], p), ref_id[i])
        np.testing.assert_array_equal(B.forward_dynamics(qa[i], dqa[i], tau[i], p), ref_fd[i])
        np.testing.assert_array_equal(B.mass_matrix(qa[i], p), ref_m[i])
        assert f(*qa[i].tolist(), *dqa[i].tolist(), *tau[i].tolist()) == tuple(ref_fd[i].tolist())
        q, v, t = qa[i].tolist(), dqa[i].tolist(), tau[i].tolist()  # the numpy kernel's float path itself
        assert tuple(ref_fd[i].tolist()) == F.forward_dynamics_scalar(F.constants(p), *q, *v, *t, __import__("math").sqrt)


@compiled_only
def test_dynamics_calls_the_compiled_entry(params, workspace, monkeypatch):
    qa, dqa, ddqa, tau = workspace
    native, calls = _native(), []

    class Spy:  # the extension, counting its calls
        def __getattr__(self, name):
            fn = getattr(native, name)
            return lambda *a: calls.append(name) or fn(*a)

    monkeypatch.setattr(B, "_native", Spy())
    out = dynamics.forward_dynamics(qa[5], dqa[5], tau[5], params)
    dynamics.inverse_dynamics(qa[:9], dqa[:9], ddqa[:9], params)
    dynamics.inverse_dynamics(qa[:9].tolist(), dqa[0], ddqa[:9], params)  # converted, broadcast, then compiled
    assert calls == ["forward_dynamics", "inverse_dynamics", "inverse_dynamics", "inverse_dynamics"]
    np.testing.assert_allclose(out, ddqa[5], rtol=0, atol=1e-9)  # round trip through the inverse dynamics


def test_alternating_parameter_sets_and_the_default(params, other, workspace):
    """The last parameter set is remembered by identity: alternating sets, and None (the paper's), stay right."""
    qa, dqa, ddqa, _ = workspace
    x = (qa[11], dqa[11], ddqa[11])
    ref = {id(p): _numpy(B.inverse_dynamics, *x, p) for p in (params, other)}
    for p in (params, other, other, params, None, other, None):
        want = ref[id(params if p is None else p)]
        np.testing.assert_array_equal(dynamics.inverse_dynamics(*x, p), want)
        np.testing.assert_array_equal(dynamics.forward_dynamics(qa[:3], dqa[:3], np.tile(want, (3, 1)), p)[0],
                                      _numpy(B.forward_dynamics, qa[0], dqa[0], want, params if p is None else p))
    assert dynamics.forward_dynamics is B.forward_dynamics  # no wrapper on the shortest path


@compiled_only
def test_batch_shapes_blocks_and_broadcasting(params, workspace):
    qa, dqa, ddqa, _ = workspace
    n = 4096 + 2 * _native().BLOCK + 5  # partial blocks, and a batch run with the GIL released
    q, v, a = (np.resize(x, (n, 3)) for x in (qa, dqa, ddqa))
    ref = _numpy(B.inverse_dynamics, q, v, a, params)
    np.testing.assert_array_equal(B.inverse_dynamics(q, v, a, params), ref)
    got = B.inverse_dynamics(q[:4 * 1029].reshape(4, -1, 3), v[:4116].reshape(4, -1, 3), a[:4116].reshape(4, -1, 3),
                             params)
    np.testing.assert_array_equal(got, ref[:4116].reshape(4, -1, 3))
    np.testing.assert_array_equal(B.inverse_dynamics(q[::2], v[0], a[:1], params),
                                  _numpy(B.inverse_dynamics, q[::2], v[0], a[:1], params))
    np.testing.assert_array_equal(B.mass_matrix(q[7:8], params), _numpy(B.mass_matrix, q[7:8], params))
    np.testing.assert_array_equal(B.forward_dynamics(q[3].astype(np.float32), v[3], a[3], params),
                                  _numpy(B.forward_dynamics, q[3].astype(np.float32), v[3], a[3], params))
    assert B.mass_matrix(q[:0], params).shape == (0, 3, 3) and B.inverse_dynamics(q[:1], v[:1], a[:1], params).shape == (1, 3)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        B.inverse_dynamics(np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 2)), params)


@compiled_only
def test_out_of_reach_gives_nan_like_the_numpy_kernel(params):
    far = np.array([0.0, 1.0, -1.0])  # |u| > 1
    assert np.isnan(_numpy(B.inverse_dynamics, far, far, far, params)).all()
    assert np.isnan(B.inverse_dynamics(far, far, far, params)).all()
    assert np.isnan(B.forward_dynamics(np.tile(far, (3, 1)), far, far, params)).all()


@compiled_only
def test_the_entries_refuse_what_they_cannot_take(params):
    native, k = _native(), B.prepared(params)[1]
    x = np.full(3, 0.01)
    assert native.inverse_dynamics(k[:-1], x, x, x) is NotImplemented  # wrong constants
    assert native.inverse_dynamics(k, x, x, x.reshape(1, 3)) is NotImplemented  # shapes differ
    assert native.inverse_dynamics(k, x[None, :].T.copy(), x, x) is NotImplemented  # (3, 1)
    assert native.inverse_dynamics(k, x.astype(np.float32), x, x) is NotImplemented
    assert native.inverse_dynamics(k, x.tolist(), x, x) is NotImplemented
    with pytest.raises(TypeError, match="takes the constants and 3 arrays"):
        native.inverse_dynamics(k, x, x)
    with pytest.raises(TypeError, match="float64"):
        native.forward_dynamics_floats(k[:3], *range(9))
    with pytest.raises(TypeError, match="x must be"):
        native.simulate_rk4(k, np.zeros(3), np.zeros((2, 6)), np.arange(2.0), np.zeros((2, 3)), np.zeros((1, 3)), 0, 1)


def test_without_the_extension_the_numpy_kernel_runs(params, workspace):
    """A process in which the extension cannot be imported: the numpy back end, the same numbers."""
    qa, dqa, ddqa, tau = workspace
    code = (
        "import sys, json; sys.modules['pps3_pin.codegen.native'] = None\n"  # the import is blocked
        "import numpy as np\n"
        "from pps3_pin.codegen import compiled\n"
        "from pps3_pin.closed_form import backends, dynamics\n"
        "from pps3_pin.mechanism.params import Params\n"
        "x = np.array(json.loads(sys.stdin.read()))\n"
        "p = Params.paper()\n"
        "f = compiled.scalar_forward_dynamics(p)\n"
        "try:\n"
        "    backends.select_backend('compiled'); refused = ''\n"
        "except backends.BackendError as exc:\n"
        "    refused = str(exc)\n"
        "print(json.dumps({'backend': backends.backend(), 'status': backends.backend_status(), 'refused': refused,\n"
        "  'id': dynamics.inverse_dynamics(x[0], x[1], x[2], p).tolist(),\n"
        "  'fd': dynamics.forward_dynamics(x[0][7], x[1][7], x[3][7], p).tolist(),\n"
        "  'fd_float': list(f(*x[0][7], *x[1][7], *x[3][7]))}))\n"
    )
    data = json.dumps([qa[:50].tolist(), dqa[:50].tolist(), ddqa[:50].tolist(), tau[:50].tolist()])
    env = {k: v for k, v in os.environ.items() if k != "PPS3_COMPILED"}  # the missing extension is the reason
    out = subprocess.run([sys.executable, "-c", code], input=data, capture_output=True, text=True, check=True, env=env)
    got = json.loads(out.stdout)
    assert got["backend"] == "numpy" and "the C extension pps3_pin.codegen.native is not built" in got["status"]
    assert got["refused"].startswith("the compiled kernel is not available: the C extension")
    np.testing.assert_array_equal(got["id"], _numpy(B.inverse_dynamics, qa[:50], dqa[:50], ddqa[:50], params))
    np.testing.assert_array_equal(got["fd"], _numpy(B.forward_dynamics, qa[7], dqa[7], tau[7], params))  # bitwise
    np.testing.assert_allclose(got["fd_float"], ddqa[7], atol=1e-9)


def test_nothing_is_chosen_at_import_the_default_on_first_use():
    """Importing the closed form imports no extension and chooses nothing; the first call chooses the default
    back end, makes the entries once and leaves plain module look-ups (no ``__getattr__`` hook) behind."""
    code = (
        "import sys, numpy as np\n"
        "from pps3_pin.closed_form import backends, dynamics, kernel, model\n"
        "from pps3_pin.codegen import compiled\n"
        "from pps3_pin.mechanism.params import Params\n"
        "def state():\n"
        "    return ['pps3_pin.codegen.native' in sys.modules, '__getattr__' in vars(dynamics),\n"
        "            '__getattr__' in vars(backends), 'inverse_dynamics' in vars(backends)]\n"
        "before = state()\n"
        "t = dynamics.inverse_dynamics(np.full(3, 0.01), np.zeros(3), np.zeros(3), Params.paper())\n"
        "print(before, state(), backends.backend(), type(dynamics.inverse_dynamics).__name__,\n"
        "      dynamics.forward_dynamics is backends.forward_dynamics, t.tolist() == kernel.evaluate(\n"
        "      kernel.inverse_dynamics_scalar, kernel.constants(Params.paper()), [np.full(3, 0.01), np.zeros(3), np.zeros(3)],\n"
        "      3).tolist())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    native = B.backend() == "compiled"
    assert out.stdout.split() == ["[False,", "True,", "True,", "False]", f"[{native},", "False,", "False,", "True]",
                                  B.backend(), "Entry" if native else "function", "True", "True"]


def test_a_back_end_chosen_before_the_first_look_up():
    """numpy chosen first: the functions are what the default makes them (the extension's callables where the
    default is compiled), and they take the compiled back end chosen later."""
    code = (
        "import numpy as np\n"
        "from pps3_pin.closed_form import backends, dynamics\n"
        "from pps3_pin.mechanism.params import Params\n"
        "backends.select_backend('numpy')\n"
        "f, x, p = dynamics.inverse_dynamics, np.full(3, 0.01), Params.paper()\n"
        "a = f(x, x, x, p)\n"
        "try:\n"
        "    backends.select_backend('compiled')\n"
        "except backends.BackendError:\n"
        "    pass\n"
        "print(type(f).__name__, backends.backend(), f(x, x, x, p).tolist() == a.tolist())"
    )
    try:  # what select_backend("compiled") gives here, whatever PPS3_COMPILED says
        with B.using_backend("compiled"):
            can = "compiled"
    except B.BackendError:
        can = "numpy"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["Entry" if B.backend() == "compiled" else "function", can, "True"]


def test_switched_off_by_the_environment():
    code = (
        "import sys, numpy as np; from pps3_pin.closed_form import backends, dynamics; "
        "from pps3_pin.mechanism.params import Params; "
        "t = dynamics.inverse_dynamics(np.full(3, 0.01), np.zeros(3), np.zeros(3), Params.paper()); "
        "print(backends.backend(), 'pps3_pin.codegen.native' in sys.modules, np.isfinite(t).all())"
    )
    env = {**os.environ, "PPS3_COMPILED": "0"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["numpy", "False", "True"]


def test_version_says_which_kernel_runs():
    code = "import sys; from comparisons.cli.main import main; sys.exit(main(['--version']))"
    for env, expect in (({**os.environ, "PPS3_COMPILED": "0"}, "numpy (the compiled kernel is switched off by PPS3_COMPILED=0)"),
                        (os.environ, B.backend_status())):
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        assert out.stdout.splitlines()[1] == f"closed-form kernel: {expect}"


def test_select_and_using_backend(params):
    before = B.backend()
    x = np.full(3, 0.01)
    with B.using_backend("numpy"):
        assert B.backend() == "numpy" and B.backend_status() == "numpy (selected)" and not compiled.available()
        assert compiled.try_simulate(x, x, None, 0.0, 1.0, 0.1, params, None) is None
        np.testing.assert_array_equal(B.inverse_dynamics(x, x, x, params),
                                      F.inverse_dynamics_scalar(F.constants(params), *x, *x, *x, np.sqrt))
    assert B.backend() == before
    with pytest.raises(B.BackendError, match="unknown kernel back end 'fast'"):
        B.select_backend("fast")
    assert B.backend() == before


def test_a_build_older_than_its_source_is_not_used(tmp_path, monkeypatch):
    """A native.c beside the module naming another digest than the one compiled in: numpy, and why."""
    import types

    digest = extension.DIGEST_LINE.search(Path(extension.__file__).with_name("native.c").read_text()).group(1)
    if compiled.available():
        assert _native().SOURCE_DIGEST == digest  # the build in use is the committed source's
    (tmp_path / "native.c").write_text(f'/* generated */\n#define SOURCE_DIGEST "{"0" * 16}"\n')
    fake = types.ModuleType("pps3_pin.codegen.native")
    fake.__file__, fake.SOURCE_DIGEST = str(tmp_path / "native.so"), digest
    with monkeypatch.context() as m:
        m.setitem(sys.modules, "pps3_pin.codegen.native", fake)
        m.delenv("PPS3_COMPILED", raising=False)
        assert B.select_backend() == "numpy" and "the built extension is older than" in B.backend_status()
        with pytest.raises(B.BackendError, match="rebuild it"):
            B.select_backend("compiled")
        fake.SOURCE_DIGEST = "0" * 16  # the same digest: used
        assert B.select_backend() == "compiled" and B.native_module() is fake
    B.select_backend()  # the real default again
    assert B.native_module() is not fake


def test_tracer_refuses_value_dependent_branches():
    g = codegen.Graph()
    x = g.input("x")
    with pytest.raises(codegen.CodegenError, match="branches on a value"):
        if x * 2.0:
            pass
    with pytest.raises(codegen.CodegenError, match="converts a traced value"):
        float(x)
    assert (x * 1.0) is x and (x + 0.0) is x and (0.0 * x) == 0.0 and (2.0 * 3.0) == 6.0
    y = x * x + 2.0 * x
    assert g.count([y]) == {"*": 2, "+": 1} and (x * x).id == (x * x).id  # shared sub-expression


@compiled_only
def test_compiled_simulation_equals_the_python_simulator(params):
    from pps3_pin.closed_form.model import ClosedFormModel
    from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, simulate
    from pps3_pin.errors import WorkspaceError
    from pps3_pin.mechanism.trajectory import paper_trajectory

    tr = paper_trajectory(params)
    forces = PiecewiseLinear(tr.t, B.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params))
    ref = _numpy(simulate, Simulator(ClosedFormModel(params)), tr.qa[0], tr.dqa[0], forces, 0.0, 0.5, 1e-3)
    got = simulate(Simulator(ClosedFormModel(params)), tr.qa[0], tr.dqa[0], forces, 0.0, 0.5, 1e-3)
    assert got.t.shape == (501,)
    np.testing.assert_array_equal(got.qa, ref.qa)  # the same arithmetic as the Python RK4 step: bitwise
    np.testing.assert_array_equal(got.dqa, ref.dqa)
    np.testing.assert_allclose(got.qa[-1], tr.qa[500], atol=1e-7)  # it follows the trajectory (open loop)
    push = PiecewiseLinear(np.array([0.0, 1.0]), np.full((2, 3), 200.0))  # far beyond the weight: leaves the stroke
    with pytest.raises(WorkspaceError, match=r"left the workspace at t = 0\.\d+ s \(active stroke\)") as err:
        simulate(Simulator(ClosedFormModel(params)), np.full(3, 0.012), np.zeros(3), push, 0.0, 1.0, 1e-3)
    with pytest.raises(WorkspaceError) as ref_err:
        _numpy(simulate, Simulator(ClosedFormModel(params)), np.full(3, 0.012), np.zeros(3), push, 0.0, 1.0, 1e-3)
    assert str(err.value) == str(ref_err.value)
    np.testing.assert_array_equal(err.value.partial.qa, ref_err.value.partial.qa)


@compiled_only
def test_the_c_loop_in_pieces_gives_the_states_of_one_run(params):
    """Pieces of 7 steps along the same grid (501 rows: a short last piece): bitwise the one-piece run,
    and on leaving the workspace the same error with the valid rows of the last piece."""
    from pps3_pin.closed_form.model import ClosedFormModel
    from pps3_pin.engines.simulation import PiecewiseLinear
    from pps3_pin.errors import WorkspaceError
    from pps3_pin.mechanism.trajectory import paper_trajectory

    model = ClosedFormModel(params)
    tr = paper_trajectory(params)
    forces = PiecewiseLinear(tr.t, B.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params))
    whole = model.native_simulation(tr.qa[0], tr.dqa[0], forces, 0.0, 0.5, 1e-3)
    pieces = list(model.native_pieces(tr.qa[0], tr.dqa[0], forces, 0.0, 0.5, 1e-3, chunk=7))
    assert len(pieces) == 72 and pieces[0].t[0] == 0.0 and pieces[-1].t[-1] == 0.5
    np.testing.assert_array_equal(np.concatenate([r.t for r in pieces]), whole.t)
    np.testing.assert_array_equal(np.concatenate([r.qa for r in pieces]), whole.qa)
    np.testing.assert_array_equal(np.concatenate([r.dqa for r in pieces]), whole.dqa)
    push = PiecewiseLinear(np.array([0.0, 1.0]), np.full((2, 3), 200.0))  # leaves the stroke
    with pytest.raises(WorkspaceError) as one:
        model.native_simulation(np.full(3, 0.012), np.zeros(3), push, 0.0, 1.0, 1e-3)
    done = []
    with pytest.raises(WorkspaceError) as many:
        for r in model.native_pieces(np.full(3, 0.012), np.zeros(3), push, 0.0, 1.0, 1e-3, chunk=7):
            done.append(r.qa)
    assert str(many.value) == str(one.value)
    np.testing.assert_array_equal(np.concatenate([*done, many.value.partial.qa]), one.value.partial.qa)


@compiled_only
def test_bench_rows_have_positive_values(params):
    from comparisons.bench import compiled as cb

    rows = cb.compiled_rows(params, repeats=1, min_time=1e-3)
    keys = {r["key"] for r in rows}
    assert {"compiled_fd_single_us", "compiled_fd_float_us", "compiled_id_batch_4001_us_per_sample",
            "compiled_simulation_4s_s", "numpy_fd_single_us", "ratio_fd_single_numpy_over_compiled"} <= keys
    rows += cb.c_export_rows(params) + cb.mujoco_rows(params, rows)
    assert all(np.isfinite(r["value"]) and r["value"] > 0 for r in rows)
    assert len(cb.format_rows(rows).splitlines()) == len(rows)


def test_constants_keep_named_tuples():
    from typing import NamedTuple

    class Pair(NamedTuple):
        a: float
        b: tuple

    g = codegen.Graph()
    K, flat = codegen.symbolic_constants(g, Pair(1.5, (2.0, 3.0)))
    assert isinstance(K, Pair) and flat == [1.5, 2.0, 3.0] == codegen.flatten_constants(Pair(1.5, (2.0, 3.0)))
    assert [g.nodes[x.id][1][0] for x in (K.a, *K.b)] == ["k[0]", "k[1]", "k[2]"]

"""The compiled kernel functions as Python callables, and batches split over threads: the numbers and the
behaviour of the Python functions they replace."""

import inspect
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from comparisons.crosscheck.samplers import standard_set
from pps3_pin.closed_form import dynamics
from pps3_pin.closed_form import backends as B
from pps3_pin.codegen import compiled

compiled_only = pytest.mark.skipif(not compiled.available(), reason=f"compiled path not in use: {compiled.status()}")
ENTRIES = ("inverse_dynamics", "forward_dynamics")


@pytest.fixture(scope="module")
def samples(params):
    s = standard_set(params, n_uniform=500, seed=3)
    with B.using_backend("numpy"):
        tau = B.inverse_dynamics(s.qa, s.dqa, s.ddqa, params)
    return s.qa, s.dqa, s.ddqa, tau


def _numpy(fn, *args, **kwargs):
    with B.using_backend("numpy"):
        return fn(*args, **kwargs)


@compiled_only
@pytest.mark.parametrize("name", ENTRIES)
def test_the_entries_carry_the_python_functions_name_signature_and_doc(name):
    f = getattr(B, name)
    py = f.__wrapped__
    assert type(f).__name__ == "Entry" and inspect.isfunction(py) and getattr(dynamics, name) is f
    assert (f.__name__, f.__qualname__, f.__module__, f.__doc__) == (name, name, "pps3_pin.closed_form.backends", py.__doc__)
    assert inspect.signature(f) == inspect.signature(py)
    assert list(inspect.signature(f).parameters) == ["qa", "dqa", "ddqa" if name == "inverse_dynamics" else "tau", "params"]
    assert pickle.loads(pickle.dumps(f)) is f and repr(f) == f"<compiled kernel function {name}>"

    class Holder:  # read from a class, bound to the instance as a function would be
        g = f

    assert Holder.g is f and Holder().g.__func__ is f


@compiled_only
@pytest.mark.parametrize("name", ENTRIES)
def test_every_call_gives_what_the_python_function_gives(params, samples, name):
    f = getattr(B, name)
    py = f.__wrapped__
    qa, dqa, ddqa, tau = samples
    third = ddqa if name == "inverse_dynamics" else tau
    calls = [
        ((qa[4], dqa[4], third[4], params), {}),  # the shortest path
        ((qa[4], dqa[4], third[4]), {"params": params}),
        ((qa[4], dqa[4], third[4]), {}),  # the paper's parameters
        ((qa[4], dqa[4], third[4], None), {}),
        ((qa[:40], dqa[:40], third[:40], params), {}),
        ((qa[:40].reshape(2, 20, 3), dqa[:40].reshape(2, 20, 3), third[:40].reshape(2, 20, 3), params), {}),
        ((qa[4].tolist(), list(dqa[4]), tuple(third[4]), params), {}),  # converted
        ((qa[4].astype(np.float32), dqa[4], third[4], params), {}),
        ((qa[:40:2], dqa[:40:2], third[:40:2], params), {}),  # not contiguous
        ((qa[:40], dqa[0], third[:1], params), {}),  # broadcast
        ((qa[:0], dqa[:0], third[:0], params), {}),  # no sample
    ]
    for args, kwargs in calls:
        want = _numpy(py, *args, **kwargs)
        got = f(*args, **kwargs)
        assert type(got) is np.ndarray and got.dtype == np.float64 and got.shape == want.shape
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(_numpy(f, *args, **kwargs), want)  # the numpy back end selected: the Python path
    for args, kwargs in (((qa[4], dqa[4]), {}), ((qa[4], dqa[4], third[4], params, None), {}),
                         ((qa[4], dqa[4], third[4]), {"parameters": params})):
        with pytest.raises(TypeError) as want:
            py(*args, **kwargs)
        with pytest.raises(TypeError) as got:
            f(*args, **kwargs)
        assert str(got.value) == str(want.value)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        f(np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 2)), params)


@compiled_only
def test_batches_on_any_number_of_threads_give_the_numpy_kernels_numbers(params, samples):
    from pps3_pin.codegen import native

    qa, dqa, ddqa, tau = samples
    n = 5 * native.MIN_SLICE + 37  # five slices at most, the last one longer
    q, v, a, t = (np.resize(x, (n, 3)) for x in (qa, dqa, ddqa, tau))
    ref_id, ref_fd, ref_m = _numpy(B.inverse_dynamics, q, v, a, params), _numpy(B.forward_dynamics, q, v, t, params), \
        _numpy(B.mass_matrix, q, params)
    before = compiled.threads()
    for count in (1, 2, 3, 5, 64):
        with compiled.using_threads(count):
            assert compiled.threads() == count
            np.testing.assert_array_equal(B.inverse_dynamics(q, v, a, params), ref_id)
            np.testing.assert_array_equal(B.forward_dynamics(q, v, t, params), ref_fd)
            np.testing.assert_array_equal(B.mass_matrix(q, params), ref_m)
    assert compiled.threads() == before >= 1
    with compiled.using_threads(1000):
        assert compiled.threads() == 64  # at most 64
    with pytest.raises(ValueError, match="at least 1"):
        compiled.set_threads(0)
    assert compiled.threads() == before


def test_without_the_compiled_back_end_one_thread():
    with B.using_backend("numpy"):
        assert compiled.threads() == 1 and compiled.set_threads(4) == 1
        with pytest.raises(ValueError, match="at least 1"):
            compiled.set_threads(0)


@compiled_only
def test_the_number_of_threads_from_the_environment():
    code = "from pps3_pin.codegen import compiled; import os; print(compiled.threads(), len(os.sched_getaffinity(0)))"
    for value, expect in (("3", 3), ("1", 1), ("0", None), ("two", None), ("", None)):
        env = {**os.environ, "PPS3_THREADS": value}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        got, cpus = (int(x) for x in out.stdout.split())
        assert got == (min(cpus, 64) if expect is None else expect), value


@compiled_only
def test_batches_from_several_python_threads_with_their_own_parameters(params, samples):
    """The batches run without the GIL: threads switching the last parameter set under each other get their
    own numbers."""
    import threading

    from pps3_pin.codegen import native

    qa, dqa, ddqa, _ = samples
    n = 2 * native.MIN_SLICE + 5
    q, v, a = (np.resize(x, (n, 3)) for x in (qa, dqa, ddqa))
    sets = [params, params.replace(m_platform=params.m_platform * 1.5), params.replace(r=params.r * 1.1)]
    refs = [_numpy(B.inverse_dynamics, q, v, a, p) for p in sets]
    wrong = []

    def run(i):
        for _ in range(15):
            if not np.array_equal(B.inverse_dynamics(q, v, a, sets[i]), refs[i]):
                wrong.append(i)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(sets))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wrong == [] and not np.array_equal(refs[0], refs[1])

r"""The closed form's batched functions of Eq. 47, and the choice of what evaluates them.

:func:`inverse_dynamics` (:math:`\tau_a = \tilde M\ddot q_a + \tilde C\dot q_a + \tilde N`, N),
:func:`forward_dynamics` (:math:`\ddot q_a = \tilde M^{-1}(\tau_a - \tilde C\dot q_a - \tilde N)`, m/s^2),
:func:`mass_matrix` (:math:`\tilde M`, Eq. 48, kg) and :func:`force_terms` (the parts of Eq. 47) run the
kernel's maths (:mod:`pps3_pin.closed_form.kernel`) on one of :data:`BACKENDS`:

- ``"compiled"``: the C extension :mod:`pps3_pin.codegen.native`, the kernel's trace compiled at install
  (:mod:`pps3_pin.codegen.extension`; bitwise the same numbers);
- ``"numpy"``: :func:`pps3_pin.closed_form.kernel.evaluate`.

The back end is chosen on first use (the first call of any function here, or the first look-up of
:func:`inverse_dynamics` / :func:`forward_dynamics`), or explicitly by :func:`select_backend`; nothing is
chosen, imported or read when this module is imported. This module holds the only state of the closed form's
evaluation: the back end in use (``_native``, ``_status``) and the last parameter set (``_last``).

:func:`inverse_dynamics` and :func:`forward_dynamics` are made on their first look-up (the module's
``__getattr__``): where the compiled back end is then selected (or would be by default), the extension's
callables wrapping the Python functions (``native.entry``, which reads ``_native`` and ``_last`` from this
module's namespace at each call): the same arguments and results, the shortest path (the last parameter set, (..., 3) float64
arrays, the compiled back end still selected) in C without a Python frame, every other call the Python
function (``__wrapped__``, whose name, signature and docstring they carry). Where the default back end is
numpy (``PPS3_COMPILED=0``, no extension, a stale build) they are the Python functions themselves, which
still use the compiled back end if it is selected later.
"""

from __future__ import annotations

import os
import re
from contextlib import contextmanager
from functools import lru_cache, update_wrapper
from importlib import import_module
from pathlib import Path

import numpy as np

from pps3_pin.closed_form import kernel
from pps3_pin.closed_form.kernel import ForceTerms, KernelConstants
from pps3_pin.errors import Pps3Error
from pps3_pin.mechanism.params import Params

#: the evaluators of the kernel's functions: the C extension compiled from the kernel's trace, and numpy
BACKENDS = ("compiled", "numpy")
_native = None  #: the extension module (:mod:`pps3_pin.codegen.native`) while "compiled" is selected
_status = None  #: which back end is in use, and why (None: none chosen yet; the default on first use)
_last: tuple = (object(), None, None)  #: (params, K, k) of the last call: one identity test, no hashing


class BackendError(Pps3Error, RuntimeError):
    """An unknown back end, or the compiled one asked for where it cannot be imported."""


def select_backend(name: str | None = None) -> str:
    """Choose the evaluator of every function here (:data:`BACKENDS`) and return its name.

    ``"compiled"``: the C extension :mod:`pps3_pin.codegen.native`, the kernel's trace compiled at
    install (:mod:`pps3_pin.codegen.extension`; bitwise the same numbers); ``"numpy"``: the kernel's
    own evaluation (:func:`pps3_pin.closed_form.kernel.evaluate`); None (the default, chosen on first use):
    compiled when the extension can be imported and the environment variable ``PPS3_COMPILED`` is not
    ``0``, else numpy. Asking for ``"compiled"`` where it cannot be imported raises :class:`BackendError`."""
    global _native, _status
    _native, _status = _choose(name)
    return "numpy" if _native is None else "compiled"


def _choose(name: str | None) -> tuple:
    """``(extension module or None, status line)`` that :func:`select_backend` would select for ``name``
    (its :class:`BackendError` included), without selecting it."""
    if name is not None and name not in BACKENDS:
        raise BackendError(f"unknown kernel back end {name!r} (known: {', '.join(BACKENDS)})")
    if name == "numpy" or name is None and os.environ.get("PPS3_COMPILED", "").strip() == "0":
        return None, "numpy (selected)" if name else "numpy (the compiled kernel is switched off by PPS3_COMPILED=0)"
    try:
        native = import_module("pps3_pin.codegen.native")
    except ImportError as exc:
        why = ("the C extension pps3_pin.codegen.native is not built: was there a C compiler at install?"
               if isinstance(exc, ModuleNotFoundError) else f"the C extension cannot be imported: {exc}")
        if name == "compiled":
            raise BackendError(f"the compiled kernel is not available: {why}") from None
        return None, f"numpy ({why})"
    stale = _stale_build(native)
    if stale:
        if name == "compiled":
            raise BackendError(f"the compiled kernel is not available: {stale}")
        return None, f"numpy ({stale})"
    return native, "compiled (the C extension pps3_pin.codegen.native)"


def _selected() -> None:
    """The default back end (:func:`select_backend`) if none is chosen yet: the first use."""
    if _status is None:
        select_backend()


def _stale_build(native) -> str:
    """Why the built extension must not be used ('' if it may): its source ``native.c``, where it lies beside
    the module (a source tree, a wheel), names a digest other than the one compiled in (regenerated, not rebuilt)."""
    source = Path(native.__file__).with_name("native.c")
    try:
        with open(source, encoding="utf-8") as fh:
            head = fh.read(4096)
    except OSError:  # no source beside the module: nothing to compare
        return ""
    found = re.search(r'^#define SOURCE_DIGEST "([0-9a-f]{16})"$', head, re.M)
    if found and found.group(1) != getattr(native, "SOURCE_DIGEST", None):
        return f"the built extension is older than {source}: rebuild it (pip install -e .)"
    return ""


def backend() -> str:
    """The name of the back end in use (:func:`select_backend`; the default chosen now if none is yet)."""
    _selected()
    return "numpy" if _native is None else "compiled"


def backend_status() -> str:
    """One line: the back end in use and why, e.g. ``numpy (the compiled kernel is switched off by PPS3_COMPILED=0)``."""
    _selected()
    return _status


def native_module():
    """The extension module while the compiled back end is selected, else None (for :mod:`pps3_pin.codegen.compiled`)."""
    _selected()
    return _native


@contextmanager
def using_backend(name: str):
    """Inside this block the back end ``name`` is selected (:func:`select_backend`); the previous one after it."""
    global _native, _status
    saved = _native, _status
    select_backend(name)
    try:
        yield
    finally:
        _native, _status = saved


_flat = lru_cache(maxsize=64)(kernel.flat_constants)  #: flat_constants of the (cached) constant sets


@lru_cache(maxsize=32)
def _prepared(params: Params) -> tuple[KernelConstants, np.ndarray]:
    K = kernel.constants(params)
    return K, _flat(K)


def prepared(params: Params) -> tuple[KernelConstants, np.ndarray]:
    """``(constants(params), flat_constants(...))`` (``params`` None: the paper's), cached: the last parameter
    set by identity, then by value."""
    global _last
    last = _last
    if last[0] is not params:
        last = _last = (params, *_prepared(Params.paper() if params is None else params))
    return last[1], last[2]


#: the compiled entry of each scalar function (the names of :data:`pps3_pin.codegen.trace.FUNCTIONS`)
_NATIVE_NAMES = {kernel.inverse_dynamics_scalar: "inverse_dynamics", kernel.forward_dynamics_scalar: "forward_dynamics",
                 kernel.mass_matrix_scalar: "mass_matrix"}


def _batched(func, K: KernelConstants, arrays: list, n_out: int) -> np.ndarray:
    """Run ``func(K, *components, sqrt)`` on (..., 3) arrays, broadcast: compiled when selected, else numpy
    (:func:`pps3_pin.closed_form.kernel.evaluate`). The public functions below first offer their arguments
    to the compiled entry as they are (float64 C-contiguous arrays of one shape); this is the path of every
    other input."""
    _selected()
    if _native is None:
        return kernel.evaluate(func, K, arrays, n_out)
    shape, flat = kernel.broadcast_rows(arrays)
    res = getattr(_native, _NATIVE_NAMES[func])(_flat(K), *flat)
    if res is NotImplemented:  # (no sample at all: the numpy path)
        res = kernel.evaluate(func, K, flat, n_out)
    return res.reshape(shape[:-1] + (n_out,))


def _public(func):
    """``func`` under its public name (its own without the leading underscore), which only
    :func:`__getattr__` binds: the Python function of :func:`inverse_dynamics` or :func:`forward_dynamics`."""
    func.__name__ = func.__qualname__ = func.__name__.lstrip("_")
    return func


@_public
def _inverse_dynamics(qa, dqa, ddqa, params: Params | None = None) -> np.ndarray:
    r"""Active forces :math:`\tau_a` (N, along +z) of Eq. (47), (..., 3), for qa (m), dqa (m/s), ddqa
    (m/s^2); ``params`` None: the paper's (:meth:`Params.paper`). Also :func:`pps3_pin.closed_form.dynamics.inverse_dynamics`
    (the same function), equal to the paper's route :func:`~pps3_pin.closed_form.dynamics.paper_inverse_dynamics`
    to rounding (tested)."""
    last = _last
    if last[0] is params and _native is not None:  # the shortest path: one sample or a batch, compiled
        out = _native.inverse_dynamics(last[2], qa, dqa, ddqa)
        if out is not NotImplemented:
            return out
    return _batched(kernel.inverse_dynamics_scalar, prepared(params)[0], [qa, dqa, ddqa], 3)


@_public
def _forward_dynamics(qa, dqa, tau, params: Params | None = None) -> np.ndarray:
    r""":math:`\ddot q_a = \tilde M^{-1}(\tau_a - \tilde C\dot q_a - \tilde N)` (Eq. 47 solved), (..., 3), m/s^2,
    under forces ``tau`` (N); ``params`` None: the paper's. Also :func:`pps3_pin.closed_form.dynamics.forward_dynamics`."""
    last = _last
    if last[0] is params and _native is not None:  # the shortest path: one sample or a batch, compiled
        out = _native.forward_dynamics(last[2], qa, dqa, tau)
        if out is not NotImplemented:
            return out
    return _batched(kernel.forward_dynamics_scalar, prepared(params)[0], [qa, dqa, tau], 3)


#: the functions :func:`__getattr__` makes on first look-up, by name: their Python functions
_ENTRIES = {"inverse_dynamics": _inverse_dynamics, "forward_dynamics": _forward_dynamics}


def __getattr__(name: str):
    """:func:`inverse_dynamics` and :func:`forward_dynamics`, made on their first look-up (the default back end
    chosen then if none is yet) and kept in the module's namespace: the extension's callables wrapping the
    Python functions (``native.entry``) where the compiled back end is selected or would be by default (numpy
    chosen for a while, :func:`using_backend`, does not change what they are), else the Python functions.
    Then this hook removes itself: CPython does not specialize the attribute look-ups of a module that has a
    ``__getattr__`` (about 15 ns more per look-up, on the shortest path of a call)."""
    if name not in _ENTRIES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    _selected()
    native = _native if _native is not None else _choose(None)[0]  # numpy chosen for now: as the default would
    make = getattr(native, "entry", None)
    space = globals()
    for key, func in _ENTRIES.items():
        if key not in space:
            space.setdefault(key, func if make is None else update_wrapper(make(key, func, space), func))
    space.pop("__getattr__", None)
    return space[name]


def __dir__() -> list[str]:
    return sorted({*globals(), *_ENTRIES})


def mass_matrix(qa, params: Params) -> np.ndarray:
    r""":math:`\tilde M(q_a)` (Eq. 48), (..., 3, 3), kg."""
    out = _batched(kernel.mass_matrix_scalar, kernel.constants(params), [qa], 9)
    return out.reshape(out.shape[:-1] + (3, 3))


def force_terms(qa, dqa, ddqa, params: Params) -> ForceTerms:
    r"""The parts of Eq. (47) from the kernel with terms switched off: inertial (:math:`\dot q_a = 0`,
    no gravity or springs), Coriolis/centrifugal (:math:`\ddot q_a = 0`, none), gravity and stiffness
    (at rest, one of the two)."""
    K = kernel.constants(params)
    K0 = kernel.switched(K, gravity=False, springs=False)
    qa = np.asarray(qa, dtype=float)
    zero = np.zeros(np.broadcast_shapes(qa.shape, np.shape(dqa), np.shape(ddqa)))
    scalar = kernel.inverse_dynamics_scalar
    return ForceTerms(
        _batched(scalar, K0, [qa, zero, ddqa], 3),
        _batched(scalar, K0, [qa, dqa, zero], 3),
        _batched(scalar, kernel.switched(K, springs=False), [qa, zero, zero], 3),
        _batched(scalar, kernel.switched(K, gravity=False), [qa, zero, zero], 3),
    )

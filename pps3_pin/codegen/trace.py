r"""Code generated from the closed-form kernel: a tracer and its C emitter.

The fused kernel (:mod:`pps3_pin.closed_form.kernel`, Eq. 47) is written with
arithmetic, a passed ``sqrt``, tuple access and control flow that does not
depend on values. Calling it with :class:`Expr` tracer objects instead of
floats records every operation in a :class:`Graph`: a straight-line expression
DAG (a directed acyclic graph, one node per operation) with

- common sub-expressions shared (hash-consing: an operation on the same
  operands is recorded once; ``+`` and ``*`` commute exactly in IEEE 754, so
  their operands are put in a canonical order);
- operations on two numbers done in Python (the same IEEE 754 double
  arithmetic the kernel does on floats);
- the exact identities :math:`x+0 = x-0 = x\cdot1 = x/1 = x` and
  :math:`0\cdot x = 0` (for finite :math:`x`, which holds inside the workspace) applied.

The parameters K are either numbers (baked in as literals: the C export) or
traced inputs ``k[i]`` (one program for every parameter set: the C extension). The
emitter writes one assignment per node in the order recorded, which is the kernel's
own order of operations, so the generated code gives the kernel's numbers bit for bit
(no reassociation; compiled without fused multiply-add contraction). The files are
assembled by :mod:`pps3_pin.codegen.extension` (the extension's ``native.c``) and
:mod:`pps3_pin.codegen.c` (the C99 export); :func:`kernel` is the one place that names the
kernel's functions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

from closed_loop import shown
from pps3_pin.closed_form import kernel as numpy_kernel
from pps3_pin.errors import Pps3Error


class CodegenError(Pps3Error, TypeError):
    """The traced function did something a straight-line program cannot record."""


_COMMUTATIVE = {"+", "*"}
_FOLD = {"+": float.__add__, "-": float.__sub__, "*": float.__mul__, "/": float.__truediv__}


class Expr:
    """A traced value: node ``id`` of ``graph``. Supports ``+ - * /``, unary ``-`` and ``graph.sqrt``."""

    __slots__ = ("graph", "id")

    def __init__(self, graph: Graph, id: int):
        self.graph, self.id = graph, id

    def __add__(self, o):
        return self.graph.op("+", self, o)

    def __radd__(self, o):
        return self.graph.op("+", o, self)

    def __sub__(self, o):
        return self.graph.op("-", self, o)

    def __rsub__(self, o):
        return self.graph.op("-", o, self)

    def __mul__(self, o):
        return self.graph.op("*", self, o)

    def __rmul__(self, o):
        return self.graph.op("*", o, self)

    def __truediv__(self, o):
        return self.graph.op("/", self, o)

    def __rtruediv__(self, o):
        return self.graph.op("/", o, self)

    def __neg__(self):
        return self.graph.op("neg", self)

    def __pos__(self):
        return self

    def __bool__(self):
        raise CodegenError("the traced kernel branches on a value; only value-independent control flow can be traced")

    def __float__(self):
        raise CodegenError("the traced kernel converts a traced value to a number")


Operand = Expr | float


class Graph:
    """The recorded DAG: ``nodes[i] = (op, args)`` with ``op`` one of ``in + - * / neg sqrt`` and
    ``args`` node ids (int) or literals (float); ``in`` nodes carry their name."""

    def __init__(self):
        self.nodes: list[tuple[str, tuple]] = []
        self._memo: dict[tuple, int] = {}

    def input(self, name: str) -> Expr:
        self.nodes.append(("in", (name,)))
        return Expr(self, len(self.nodes) - 1)

    def _arg(self, x: Operand):
        if isinstance(x, Expr):
            if x.graph is not self:
                raise CodegenError("operands from two different traces")
            return x.id
        if isinstance(x, (int, float)) and not isinstance(x, bool):
            return float(x)
        raise CodegenError(f"cannot trace an operand of type {type(x).__name__}")

    def op(self, op: str, *xs: Operand) -> Operand:
        """Record ``op`` on ``xs`` (or fold it), returning an :class:`Expr` or a float."""
        args = tuple(self._arg(x) for x in xs)
        consts = [isinstance(a, float) for a in args]
        if all(consts):
            return -args[0] if op == "neg" else math.sqrt(args[0]) if op == "sqrt" else _FOLD[op](*args)
        if op in ("+", "-") and args[1] == 0.0 and consts[1]:
            return xs[0]
        if op == "+" and consts[0] and args[0] == 0.0:
            return xs[1]
        if op == "-" and consts[0] and args[0] == 0.0:
            return self.op("neg", xs[1])
        if op in ("*", "/") and consts[1] and args[1] == 1.0:
            return xs[0]
        if op == "*" and consts[0] and args[0] == 1.0:
            return xs[1]
        if op in ("*", "/") and consts[0] and args[0] == 0.0 or op == "*" and consts[1] and args[1] == 0.0:
            return 0.0
        if op in _COMMUTATIVE:
            args = tuple(sorted(args, key=lambda a: (isinstance(a, float), a)))
        key = (op, tuple((type(a), repr(a)) for a in args))
        if key not in self._memo:
            self.nodes.append((op, args))
            self._memo[key] = len(self.nodes) - 1
        return Expr(self, self._memo[key])

    def sqrt(self, x: Operand) -> Operand:
        """The square root, traced (the ``sqrt`` the kernel is given)."""
        return self.op("sqrt", x)

    def needed(self, outputs: Sequence[Operand]) -> set[int]:
        """Ids of the nodes the ``outputs`` depend on (themselves included)."""
        seen: set[int] = set()
        stack = [o.id for o in outputs if isinstance(o, Expr)]
        while stack:
            i = stack.pop()
            if i not in seen:
                seen.add(i)
                stack.extend(a for a in self.nodes[i][1] if isinstance(a, int) and self.nodes[i][0] != "in")
        return seen

    def count(self, outputs: Sequence[Operand]) -> dict[str, int]:
        """Operations per kind behind ``outputs`` (inputs not counted)."""
        out: dict[str, int] = {}
        for i in self.needed(outputs):
            op = self.nodes[i][0]
            if op != "in":
                out[op] = out.get(op, 0) + 1
        return out


def symbolic_constants(graph: Graph, K, name: str = "k") -> tuple[object, list[float]]:
    """K with every number replaced by the traced input ``name[i]``; also the flat list of K's numbers."""
    flat: list[float] = []

    def walk(x):
        if isinstance(x, (tuple, list)):
            items = [walk(y) for y in x]
            return type(x)(*items) if hasattr(x, "_fields") else tuple(items)  # NamedTuples keep their type
        flat.append(float(x))
        return graph.input(f"{name}[{len(flat) - 1}]")

    return walk(K), flat


def flatten_constants(K) -> list[float]:
    """The numbers of K in the order of :func:`symbolic_constants` (depth first)."""
    if isinstance(K, (tuple, list)):
        return [x for y in K for x in flatten_constants(y)]
    return [float(K)]


@dataclass
class Trace:
    """A traced kernel: its graph, the input names (after K) and the outputs."""

    graph: Graph
    inputs: list[str]
    outputs: list[Operand]


def trace(kernel: Callable, K, inputs: Sequence[str], symbolic: bool) -> Trace:
    """Call ``kernel(K, *inputs, sqrt)`` on tracers; K baked as literals, or traced as ``k[i]`` if ``symbolic``."""
    g = Graph()
    if symbolic:
        K, _ = symbolic_constants(g, K)
    xs = [g.input(n) for n in inputs]
    return Trace(g, list(inputs), list(kernel(K, *xs, g.sqrt)))


# ---------------------------------------------------------------- emitters
def _literal(x: float) -> str:
    """``repr`` of a finite float (shortest round-trip text, valid in C and Python), negatives in parentheses."""
    if not math.isfinite(x):
        raise CodegenError(f"cannot emit the non-finite literal {shown(x)}")
    text = repr(x)
    return f"({text})" if text.startswith("-") else text


class Emitter:
    """Writes nodes as assignments ``t<i> = a op b`` in recorded order; C (``const double``) or Python."""

    def __init__(self, graph: Graph, c: bool, prefix: str = "t"):
        self.g, self.c, self.prefix = graph, c, prefix
        self.names: dict[int, str] = {}
        self.temps = 0

    def ref(self, x) -> str:
        """Text of an operand: a literal, an input's name or the variable of an emitted node."""
        if isinstance(x, Expr):
            x = x.id
        if isinstance(x, float):
            return _literal(x)
        return self.names[x]

    def emit(self, outputs: Sequence[Operand], indent: str = "    ") -> list[str]:
        """Lines computing every node ``outputs`` need that is not emitted yet."""
        lines = []
        for i in sorted(self.g.needed(outputs) - set(self.names)):
            op, args = self.g.nodes[i]
            if op == "in":
                self.names[i] = args[0]
                continue
            a = [self.ref(x) for x in args]
            if op == "neg":
                rhs = f"-{a[0]}"
            elif op == "sqrt":
                rhs = f"sqrt({a[0]})" if self.c else f"math.sqrt({a[0]})"
            else:
                rhs = f"{a[0]} {op} {a[1]}"
            name = f"{self.prefix}{self.temps}"
            self.temps += 1
            self.names[i] = name
            lines.append(f"{indent}const double {name} = {rhs};" if self.c else f"{indent}{name} = {rhs}")
        return lines


def sqrt_arguments(tr: Trace) -> list[Operand]:
    """The operands of every square root in the trace (they must be positive)."""
    return [Expr(tr.graph, n[1][0]) if isinstance(n[1][0], int) else n[1][0] for n in tr.graph.nodes if n[0] == "sqrt"]


# ---------------------------------------------------------------- the kernel, named in one place
@lru_cache(maxsize=1)
def kernel() -> _Kernel:
    """The kernel's functions: ``constants(params)``, ``inverse_dynamics_scalar``, ``forward_dynamics_scalar``,
    ``mass_matrix_scalar`` and ``geometry`` (the configuration terms, for the workspace test of the C export)."""
    k = numpy_kernel
    return _Kernel(k.constants, k.inverse_dynamics_scalar, k.forward_dynamics_scalar, k.mass_matrix_scalar, k._geometry)


@dataclass(frozen=True)
class _Kernel:
    constants: Callable
    inverse_dynamics_scalar: Callable
    forward_dynamics_scalar: Callable
    mass_matrix_scalar: Callable
    geometry: Callable


#: (name, kernel attribute, input names, number of outputs) of the three generated functions.
FUNCTIONS = (
    ("inverse_dynamics", "inverse_dynamics_scalar", ("q1", "q2", "q3", "v1", "v2", "v3", "a1", "a2", "a3"), 3),
    ("forward_dynamics", "forward_dynamics_scalar", ("q1", "q2", "q3", "v1", "v2", "v3", "f1", "f2", "f3"), 3),
    ("mass_matrix", "mass_matrix_scalar", ("q1", "q2", "q3"), 9),
)


def traces(K, symbolic: bool) -> dict[str, Trace]:
    """The three kernels traced with the constants K (see :func:`trace`)."""
    kern = kernel()
    return {name: trace(getattr(kern, attr), K, inputs, symbolic) for name, attr, inputs, _ in FUNCTIONS}

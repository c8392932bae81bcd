"""The layout of the tree, read from the source (the AST; nothing is imported).

* The top-level Python packages are ``closed_loop``, ``pps3_pin`` and ``comparisons``.
* No import circle among their modules: every ``import`` statement counts, wherever it is
  (module top, inside a function, under ``if TYPE_CHECKING:``).
* No module imports another module's underscore names, nor a private (underscore) module of
  another package; the tests are held to this too.
* ``closed_loop`` names no particular mechanism (no "pps3" or "3PPS" in any of its files).
* One Gauss-Newton: only ``closed_loop.solve`` has a function whose loop solves a linear system and steps
  a configuration by it (:func:`newton_loops`); every back end calls it with its own residual.
* Modules outside the ``closed_loop`` package itself (its sub-packages ``closed_loop.mujoco``,
  ``closed_loop.cli``, ... included) use only ``closed_loop``'s public names: those listed in
  ``closed_loop.__all__``, imported from ``closed_loop``, not from its modules.
* The closed form's kernel (``pps3_pin/closed_form/kernel.py``) is its maths alone: no ``global`` or
  ``nonlocal`` statement, nothing at module level but the docstring, imports, definitions (functions,
  classes) and names bound to literal constants, and no import of the back ends (``pps3_pin.codegen``,
  ``pps3_pin.closed_form.backends``) or of what chooses one (``os``, ``importlib``).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("closed_loop", "pps3_pin", "comparisons")


def _modules(top: Path, base: str = "") -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, is a package ``__init__``) of every ``.py`` file under ``top``."""
    out = {}
    for path in sorted(top.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


MODULES = {name: entry for top in PACKAGES for name, entry in _modules(ROOT / top).items()}
TESTS = _modules(ROOT / "tests")


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def package_of(module: str, is_package: bool) -> str:
    """The package a module belongs to (a package ``__init__`` belongs to itself)."""
    return module if is_package else module.rpartition(".")[0]


def imports(path: Path, package: str) -> list[tuple[str, str | None]]:
    """(module imported, name imported from it or None) of every import statement of the file ``path``,
    whose package is ``package`` (relative imports resolved against it). ``from a import b`` where
    ``a.b`` is a module of the project counts as importing the module ``a.b``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(alias.name, None) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(parts + ([node.module] if node.module else []))
            else:
                source = node.module
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                out.append((sub, None) if sub in MODULES else (source, alias.name))
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports."""
    return {name: {target for target, _ in imports(path, package_of(name, is_pkg)) if target in MODULES}
            for name, (path, is_pkg) in MODULES.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (or a module importing itself), Tarjan's
    algorithm, iterative."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1 or v in graph[v]:
                    found.append(sorted(component))
    return found


def test_the_top_level_packages_are_the_three_of_the_design():
    packages = sorted(p.parent.name for p in ROOT.glob("*/__init__.py"))
    assert packages == sorted(PACKAGES)


def test_the_cycle_finder_finds_a_circle_through_three_modules():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"a"}, "b": set()}) == [["a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_not_even_through_type_checking_imports():
    graph = import_graph()
    assert sum(map(len, graph.values())) > 300  # the graph is read (every package imports its own modules)
    assert graph["closed_loop.reference"] >= {"closed_loop.assembly", "closed_loop.records"}
    assert cycles(graph) == []


def test_no_module_imports_another_modules_private_names_or_another_packages_private_modules():
    leaks = []
    for name, (path, is_pkg) in {**MODULES, **TESTS}.items():
        package = package_of(name, is_pkg)
        for target, imported in imports(path, package):
            if target.split(".")[0] not in PACKAGES:
                continue
            if imported is not None and _private(imported):
                leaks.append(f"{name} imports {target}.{imported}")
            private_modules = [i for i, part in enumerate(target.split(".")) if _private(part)]
            if private_modules and ".".join(target.split(".")[: private_modules[0]]) != package:
                leaks.append(f"{name} imports the private module {target}")
    assert leaks == []


def _public_names() -> set[str]:
    """``closed_loop.__all__`` as written (a literal list)."""
    tree = ast.parse((ROOT / "closed_loop" / "__init__.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return set(ast.literal_eval(node.value))
    raise AssertionError("closed_loop/__init__.py has no literal __all__")


def test_other_packages_use_only_the_public_names_of_closed_loop():
    public = _public_names()
    assert {"ClosedLoopMechanism", "load", "flatten", "least_squares", "find_frame"} <= public
    core = {name for name, (_, is_pkg) in MODULES.items() if package_of(name, is_pkg) == "closed_loop"} - {"closed_loop"}
    leaks = []
    for name, (path, is_pkg) in MODULES.items():
        package = package_of(name, is_pkg)
        if package == "closed_loop" or package.startswith("closed_loop."):
            continue  # closed_loop's own sub-packages (its back ends, command line, I/O) may use its modules
        for target, imported in imports(path, package):
            if target in core:
                leaks.append(f"{name} imports the module {target}")
            elif target == "closed_loop" and imported is not None and imported not in public:
                leaks.append(f"{name} imports closed_loop.{imported}, not a public name")
    assert leaks == []


def test_closed_loop_names_no_particular_mechanism():
    """``closed_loop`` is a general package: no file of it (code, docstrings, pages) names the 3PPS."""
    words = ("pps3", "3pps", "3-pps")
    hits = [f"{path.relative_to(ROOT)}:{n}" for path in sorted((ROOT / "closed_loop").rglob("*"))
            if path.is_file() and path.suffix != ".pyc" and "__pycache__" not in path.parts
            for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
            if any(w in line.lower() for w in words)]
    assert len(list((ROOT / "closed_loop").rglob("*.py"))) > 50  # the package is read
    assert hits == []


#: a call of one of these in a loop steps a configuration (``pin.integrate``, ``mj_integratePos``, the core's ``advance``) ...
_STEPS = {"integrate", "mj_integratePos", "advance"}
#: ... by the solution of a linear system (a Newton loop)
_LINEAR_SOLVES = {"least_squares", "lstsq", "solve", "pinv", "solve_step"}


def newton_loops(path: Path) -> list[str]:
    """The functions of ``path`` with a loop that both solves a linear system and steps a configuration by it."""
    found = []
    for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for loop in ast.walk(fn):
            if not isinstance(loop, (ast.For, ast.While)):
                continue
            called = {c.func.attr if isinstance(c.func, ast.Attribute) else getattr(c.func, "id", "")
                      for c in ast.walk(loop) if isinstance(c, ast.Call)}
            if called & _STEPS and called & _LINEAR_SOLVES:
                found.append(fn.name)
                break
    return found


def test_one_gauss_newton_the_numerical_core_s():
    """Only :mod:`closed_loop.solve` runs a Newton loop; every back end calls it with its own residual."""
    loops = {name: newton_loops(path) for name, (path, _) in MODULES.items()}
    assert loops["closed_loop.solve"] == ["gauss_newton"]  # the rule sees the one it allows
    assert {name: found for name, found in loops.items() if found and name != "closed_loop.solve"} == {}


KERNEL = ROOT / "pps3_pin" / "closed_form" / "kernel.py"
#: what the kernel may not import: its back ends and the means of choosing one at import
KERNEL_FORBIDDEN = ("pps3_pin.codegen", "pps3_pin.closed_form.backends", "os", "importlib")


def import_time_work(source: str, package: str = "pps3_pin.closed_form") -> list[str]:
    """What a module does beyond defining things: ``global`` / ``nonlocal`` statements anywhere, module-level
    statements other than the docstring, imports, function and class definitions and names bound to literals,
    and imports of :data:`KERNEL_FORBIDDEN`; one line each (empty: the module is definitions alone)."""
    tree = ast.parse(source)
    found = [f"line {n.lineno}: {type(n).__name__.lower()} {', '.join(n.names)}"
             for n in ast.walk(tree) if isinstance(n, (ast.Global, ast.Nonlocal))]
    for i, node in enumerate(tree.body):
        if isinstance(node, (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.ClassDef)):
            continue
        if i == 0 and isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            continue  # the docstring
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            try:
                ast.literal_eval(node.value)
                continue
            except ValueError:
                pass
        found.append(f"line {node.lineno}: module-level {type(node).__name__} {ast.unparse(node)[:60]!r}")
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node, package)
            targets = [base, *(f"{base}.{a.name}" for a in node.names)]
        else:
            continue
        hits = [t for t in targets if any(t == f or t.startswith(f + ".") for f in KERNEL_FORBIDDEN)]
        found += [f"line {node.lineno}: imports {hits[-1]}"] if hits else []
    return found


def _resolve(node: ast.ImportFrom, package: str) -> str:
    """The absolute module of ``from X import ...`` in ``package``."""
    if not node.level:
        return node.module or ""
    base = package.split(".")[: len(package.split(".")) - node.level + 1]
    return ".".join([*base, *([node.module] if node.module else [])])


def test_the_rule_of_the_kernel_finds_work_state_and_back_ends():
    bad = (
        '"""doc"""\nimport os\nfrom . import backends\nfrom pps3_pin.codegen import native\nX = 1\nY = f()\n'
        "select()\n_last = (object(), None)\ndef g():\n    global X\n    X = 2\n"
    )
    found = import_time_work(bad)
    assert len(found) == 7 and found[0] == "line 10: global X", found
    assert [f.split(":")[0] for f in found[1:]] == ["line 6", "line 7", "line 8", "line 2", "line 3", "line 4"]
    assert found[-2:] == ["line 3: imports pps3_pin.closed_form.backends", "line 4: imports pps3_pin.codegen.native"]
    assert import_time_work('"""doc"""\nimport numpy as np\nCHUNK = 8192\n@cache\ndef f():\n    return np.pi\n') == []


def test_the_kernel_is_its_maths_alone():
    assert import_time_work(KERNEL.read_text(encoding="utf-8")) == []
# ------------------------------------------------------------------ one engine protocol, one registry
def _trees() -> dict[str, tuple[Path, ast.Module]]:
    return {name: (path, ast.parse(path.read_text(encoding="utf-8"), str(path))) for name, (path, _) in MODULES.items()}


def _call_name(node: ast.AST) -> str | None:
    if isinstance(node, ast.Call):
        f = node.func
        return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
    return None


def test_one_capabilities_class_and_one_engine_protocol():
    found = sorted(f"{name}.{node.name}" for name, (_, tree) in _trees().items() for node in ast.walk(tree)
                   if isinstance(node, ast.ClassDef) and node.name in ("Capabilities", "DynamicsModel", "Engine"))
    assert found == ["closed_loop.engines.protocol.Capabilities", "closed_loop.engines.protocol.Engine"]


def test_capabilities_are_declared_by_name_and_never_probed():
    bad = []
    for name, (_, tree) in _trees().items():
        for node in ast.walk(tree):
            if _call_name(node) == "Capabilities":
                bad += [f"{name}:{node.lineno} declares a capability by a constant {a.value!r}" for a in node.args
                        if isinstance(a, ast.Constant) and not isinstance(a.value, str)]
            if _call_name(node) == "getattr" and node.args:
                target, what = node.args[0], node.args[1] if len(node.args) > 1 else None
                if isinstance(target, ast.Attribute) and target.attr == "capabilities":
                    bad.append(f"{name}:{node.lineno} probes a capabilities record with getattr")
                if (isinstance(what, ast.Constant) and what.value == "capabilities"
                        and name != "closed_loop.engines.user"):
                    bad.append(f"{name}:{node.lineno} probes an object for its capabilities")
            if (isinstance(node, ast.Raise) and node.exc is not None
                    and "NotImplementedError" in ast.unparse(node.exc) and "engines" in name):
                bad.append(f"{name}:{node.lineno} raises NotImplementedError for an operation (use operation())")
    assert bad == []


def _registry_entries() -> dict[str, list[str]]:
    """Module -> the factories (``"module:name"``) of the ``EngineEntry(...)`` lines written in it."""
    out: dict[str, list[str]] = {}
    for name, (_, tree) in _trees().items():
        for node in ast.walk(tree):
            if (_call_name(node) == "EngineEntry" and node.args and isinstance(node.args[0], ast.Constant)):
                out.setdefault(name, []).append(node.args[0].value)
    return out


def _engine_classes() -> set[str]:
    """``module:Class`` of every class that declares its capabilities as a class attribute (an engine)."""
    out = set()
    for name, (_, tree) in _trees().items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                for stmt in node.body:
                    targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target] if isinstance(stmt, ast.AnnAssign) else []
                    value = getattr(stmt, "value", None)
                    if (any(isinstance(t, ast.Name) and t.id == "capabilities" for t in targets)
                            and value is not None and not isinstance(value, ast.Constant)):
                        out.add(f"{name}:{node.name}")
    return out


def test_every_engine_is_in_a_registry_and_every_entry_names_a_definition():
    entries = _registry_entries()
    assert set(entries) == {"closed_loop.engines.registry", "pps3_pin.engines.registry"}
    registered = {f for fs in entries.values() for f in fs}
    assert {"closed_loop.engines.pinocchio:PinocchioEngine", "closed_loop.engines.mujoco:MujocoFileEngine",
            "pps3_pin.closed_form.model:ClosedFormModel"} <= registered
    trees = _trees()
    for factory in registered:
        module, _, attr = factory.partition(":")
        assert module in trees, factory
        defined = {n.name for n in trees[module][1].body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
        assert attr in defined, factory
    assert _engine_classes() - registered == set()


def test_the_package_inits_of_compare_and_engines_only_re_export():
    for init in ("closed_loop/compare/__init__.py", "closed_loop/engines/__init__.py"):
        tree = ast.parse((ROOT / init).read_text(encoding="utf-8"))
        defined = [n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))]
        assert defined == [], (init, defined)


# ------------------------------------------------------------------ one naming grid for the operations
GRID_OPERATIONS = ("assemble", "complete", "inverse_dynamics", "forward_dynamics", "mass_matrix")
OLD_OPERATION_NAMES = ("actuated_forward_dynamics", "independent_forward_dynamics", "reduced_mass_matrix")


def _methods(path: Path, cls: str) -> set[str]:
    tree = ast.parse(path.read_text())
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
    return {f.name for f in node.body if isinstance(f, ast.FunctionDef) and not f.name.startswith("_")}


def test_both_mechanisms_name_their_operations_on_one_grid():
    # <op> takes actuated coordinates, <op>_independent the independent ones, forward_dynamics_tree the tree state
    grid = {*GRID_OPERATIONS, *(f"{op}_independent" for op in GRID_OPERATIONS), "forward_dynamics_tree"}
    for path, cls in ((ROOT / "closed_loop" / "mechanism.py", "ClosedLoopMechanism"),
                      (ROOT / "closed_loop" / "mujoco" / "mechanism.py", "MujocoMechanism")):
        methods = _methods(path, cls)
        assert grid <= methods, (cls, sorted(grid - methods))
        # (assemble_from: one Gauss-Newton run from a given start, the simulator's step, not an operation)
        ops = {m for m in methods if any(m.startswith(op) for op in GRID_OPERATIONS)} - {"assemble_from"}
        assert ops == grid, (cls, sorted(ops - grid))


def test_no_old_operation_name_is_left_in_closed_loop():
    # (the 3PPS closed form keeps its paper's reduced_mass_matrix, M~ of Eq. 48: another object)
    found = [f"{path.relative_to(ROOT)}: {name}" for path, _ in _modules(ROOT / "closed_loop").values()
             for name in OLD_OPERATION_NAMES if name in path.read_text()]
    assert not found, found


# ------------------------------------------------------------------ one way to read the MuJoCo mechanism
MUJOCO_MECHANISM = ROOT / "closed_loop" / "mujoco" / "mechanism.py"
MUJOCO_RECORDS = ROOT / "closed_loop" / "mujoco" / "records.py"
#: what the MuJoCo mechanism holds: its source mechanism and three frozen records (closed_loop/mujoco/records.py)
MUJOCO_STATE = {"mechanism", "compiled", "split", "numerics"}
#: the modules that operate on a MuJoCo mechanism (its protocol, closed_loop.mujoco.records.Mechanism)
MUJOCO_OPERATIONS = ("kinematics", "dynamics", "simulate", "costs")


def _class(path: Path, name: str) -> ast.ClassDef:
    return next(n for n in ast.parse(path.read_text(encoding="utf-8")).body if isinstance(n, ast.ClassDef) and n.name == name)


def public_state(cls: ast.ClassDef) -> set[str]:
    """The public attributes a class's methods assign on ``self`` (``self.x = ...``, tuple targets included)."""
    out = set()
    for node in ast.walk(cls):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, (ast.AnnAssign, ast.AugAssign)) else []
        for target in targets:
            for t in ast.walk(target):
                if (isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id == "self"
                        and not t.attr.startswith("_")):
                    out.add(t.attr)
    return out


def alias_properties(cls: ast.ClassDef) -> list[str]:
    """The properties of a class whose body only returns an attribute of an attribute of ``self`` (an alias of a
    record's field, ``return self.split.ni``)."""
    found = []
    for fn in cls.body:
        if (isinstance(fn, ast.FunctionDef) and any(isinstance(d, ast.Name) and d.id == "property" for d in fn.decorator_list)):
            body = [s for s in fn.body if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))]
            if (len(body) == 1 and isinstance(body[0], ast.Return) and isinstance(body[0].value, ast.Attribute)
                    and isinstance(body[0].value.value, ast.Attribute)):
                found.append(fn.name)
    return found


def mechanism_reads(tree: ast.AST, name: str = "mm") -> set[str]:
    """The attributes read of the variable ``name`` (``mm.split``, ``mm.closure_terms``) anywhere in ``tree``."""
    return {n.attr for n in ast.walk(tree)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == name}


def test_the_rules_of_the_mujoco_mechanism_find_a_bag_and_an_alias():
    bag = ast.parse("class M:\n    def __init__(self, m):\n        self.model, self._data = m, 1\n        self.nv = m.nv\n"
                    "    @property\n    def ni(self):\n        'doc'\n        return self.split.ni\n"
                    "    @property\n    def q(self):\n        return self.map.q(self.mechanism.q)\n")
    cls = bag.body[0]
    assert public_state(cls) == {"model", "nv"}
    assert alias_properties(cls) == ["ni"]
    assert mechanism_reads(ast.parse("def f(mm):\n    return mm.split.nv + mm.nv + other.nq\n")) == {"split", "nv"}


def test_the_mujoco_mechanism_is_its_source_and_three_frozen_records():
    cls = _class(MUJOCO_MECHANISM, "MujocoMechanism")
    assert public_state(cls) == MUJOCO_STATE
    assert alias_properties(cls) == []  # one way to read each thing: mm.split.ni, never an mm.ni beside it
    protocol = _class(MUJOCO_RECORDS, "Mechanism")
    assert {s.target.id for s in protocol.body if isinstance(s, ast.AnnAssign)} == MUJOCO_STATE
    for record in ("Compiled", "Split", "Numerics"):
        decorator = next(d for d in _class(MUJOCO_RECORDS, record).decorator_list if isinstance(d, ast.Call))
        assert {k.arg: ast.literal_eval(k.value) for k in decorator.keywords}.get("frozen") is True, record


def test_every_reader_of_a_mujoco_mechanism_reads_its_records_or_calls_its_methods():
    protocol = _class(MUJOCO_RECORDS, "Mechanism")
    members = MUJOCO_STATE | {f.name for f in protocol.body if isinstance(f, ast.FunctionDef)}
    methods = {f.name for f in _class(MUJOCO_MECHANISM, "MujocoMechanism").body
               if isinstance(f, ast.FunctionDef) and not f.name.startswith("_")}
    operations = {m: mechanism_reads(ast.parse((ROOT / "closed_loop" / "mujoco" / f"{m}.py").read_text(encoding="utf-8")))
                  for m in MUJOCO_OPERATIONS}
    assert {"split", "numerics", "compiled", "closure_terms"} <= operations["kinematics"]  # the rule sees the reads
    # the operation modules read the protocol (records and closure kernels) and call the mechanism's operations
    assert {m: sorted(reads - members - methods) for m, reads in operations.items() if reads - members - methods} == {}
    assert operations["kinematics"] | operations["dynamics"] <= members
    # and so does every other module and test that holds one as ``mm``
    others = {name: mechanism_reads(ast.parse(path.read_text(encoding="utf-8")))
              for name, (path, _) in {**MODULES, **TESTS}.items()}
    assert {name: sorted(r - members - methods) for name, r in others.items() if r - members - methods} == {}


def test_the_pinocchio_mechanism_has_no_alias_of_its_records_either():
    cls = _class(ROOT / "closed_loop" / "mechanism.py", "ClosedLoopMechanism")
    # one way to read each thing: mech.physics.damping, never a mech.damping beside it
    assert alias_properties(cls) == []
    assert not {"damping", "model", "nv", "ni", "tolerance"} & {f.name for f in cls.body if isinstance(f, ast.FunctionDef)}

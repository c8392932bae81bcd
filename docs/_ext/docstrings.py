"""How the code's docstrings are read into the API reference.

- **Cross-references that name nothing in the API are shown as code.** The build is nitpicky: a reference in a
  documentation page (``docs/**.md``) that does not resolve is an error. The docstrings, though, name things by
  the short names a reader of the module uses (``:func:`rk4_step``` inside :mod:`closed_loop.simulate`), names of
  other projects (numpy, Pinocchio, MuJoCo) and ``#:`` comments whose prose Sphinx reads as types. Those
  references, and only those (the node comes from a docstring or a signature), are rendered as literal text; the
  number of distinct targets is printed at the end of the build.
- **Bars are absolute values, not substitutions.** ``max |e(q)|`` in a docstring is the maths, not a reST
  substitution reference: a ``|`` outside inline literals, roles and ``.. math::`` blocks, and not in a table, is
  escaped before the docstring is parsed.
"""

from __future__ import annotations

import re


_SPANS = re.compile(r"(``.+?``|:[a-z:]+:`[^`]*`|`[^`]*`_?)")


def _escape_bars(line: str) -> str:
    parts = _SPANS.split(line)
    return "".join(p if i % 2 else re.sub(r"(?<!\\)\|", r"\\|", p) for i, p in enumerate(parts))


def escape_bars(lines: list[str]) -> None:
    """Escape the ``|`` of prose lines in place (not tables, literal blocks after ``::`` or directives' bodies)."""
    block_indent = None
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if block_indent is not None:
            if stripped and indent <= block_indent:
                block_indent = None
            else:
                continue
        if stripped.startswith(".. ") or line.rstrip().endswith("::"):
            block_indent = indent
            if stripped.startswith(".. "):
                continue
        if stripped.startswith(("|", "+")) or "|" not in line:
            continue
        lines[i] = _escape_bars(line)


def process_docstring(app, what, name, obj, options, lines):
    escape_bars(lines)


def _from_code(node) -> bool:
    while node is not None:
        source = node.source or ""
        if "docstring of" in source or "<autosummary>" in source:
            return True
        node = node.parent
    return False


def missing_reference(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    source = node.source or ""
    if source and not _from_code(node):  # written in a page: nitpicky applies
        return None
    targets = getattr(env, "docstring_refs_unresolved", None)
    if targets is None:
        targets = env.docstring_refs_unresolved = set()
    targets.add(node.get("reftarget", ""))
    return contnode


def build_finished(app, exception):
    targets = getattr(app.env, "docstring_refs_unresolved", set())
    if exception is None and targets:
        print(f"docstrings: {len(targets)} distinct names in docstrings and signatures resolve to nothing in the API "
              "(numpy's, Pinocchio's, short names): shown as code")  # on standard output, also under -q


def setup(app):
    app.connect("autodoc-process-docstring", process_docstring)
    app.connect("missing-reference", missing_reference)
    app.connect("build-finished", build_finished)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

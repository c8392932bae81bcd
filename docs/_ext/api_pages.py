"""The API reference, written at build time from the packages themselves (no hand list of modules).

For every package of :data:`PACKAGES` (and every sub-package), one page ``api/generated/PACKAGE.rst`` documents
the package and each of its modules with ``automodule`` (members in source order): a module added, renamed or
removed changes the reference without an edit. One page per package, not per module, keeps the site's
navigation small (and the build fast).
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

PACKAGES = ("closed_loop", "pps3_pin", "comparisons")


def _modules(package: str) -> tuple[list[str], list[str]]:
    """(modules, sub-packages) directly inside ``package``, sorted; ``__main__`` and private ones left out."""
    pkg = importlib.import_module(package)
    modules, packages = [], []
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name.startswith("_"):
            continue
        (packages if info.ispkg else modules).append(f"{package}.{info.name}")
    return sorted(modules), sorted(packages)


def _title(text: str, char: str) -> str:
    return f"{text}\n{char * len(text)}\n"


def page(package: str) -> str:
    modules, packages = _modules(package)
    out = [_title(f"``{package}``", "="), f".. automodule:: {package}\n"]
    if packages:
        out.append(".. rubric:: Sub-packages\n")
        out += [f"- :doc:`{p}`" for p in packages]
        out.append("")
    for name in modules:
        out += [_title(f"``{name}``", "-"), f".. automodule:: {name}\n"]
    return "\n".join(out) + "\n"


def all_packages() -> list[str]:
    found, todo = [], list(PACKAGES)
    while todo:
        package = todo.pop(0)
        found.append(package)
        todo += _modules(package)[1]
    return found


def write_pages(app) -> None:
    folder = Path(app.srcdir) / "api" / "generated"
    folder.mkdir(parents=True, exist_ok=True)
    wanted = {f"{p}.rst": page(p) for p in all_packages()}
    for old in folder.glob("*.rst"):
        if old.name not in wanted:
            old.unlink()
    for name, text in wanted.items():
        path = folder / name
        if not path.is_file() or path.read_text() != text:  # unchanged pages keep their time: incremental builds
            path.write_text(text)


def setup(app):
    app.connect("builder-inited", write_pages)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

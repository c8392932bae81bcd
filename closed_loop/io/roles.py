"""The files a command reads and writes, declared on its parser and checked once for every command.

Every sub-command of both command lines declares which of its arguments name files it *reads*
(:func:`input_argument`) and which name files or folders it *writes* (:func:`output_argument`), plus
the files it derives from them (:func:`derived_files`: the sidecar beside a URDF, an MJCF file's
``<include>`` files, a user model's ``FILE.py``, the sidecar a URDF export writes beside it).
:class:`closed_loop.io.cli.CommandLine` calls :func:`check_files` on the parsed arguments before the
command does any work, so one rule holds for every command, ``--force`` or not:

* an output is none of the run's inputs: the same file after resolving ``.``, ``..`` and symbolic
  links, or a hard link to it (same device and inode);
* two outputs are never the same file (nor both standard output);
* an output folder holds none of the inputs (the folder is replaced whole).

``-`` (standard input or output) and character devices (``/dev/null``) are not files here. The
refusal is one line (:class:`~closed_loop.io.CliIOError`, exit status 2). :func:`declared` tells
whether a parser declared its files: the project's tests fail for a command that does not.
"""

from __future__ import annotations

import argparse
import os
import stat
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from closed_loop.io.errors import CliIOError

#: (label, path) pairs derived from the parsed arguments: (inputs, outputs)
Derived = Callable[[argparse.Namespace], tuple[Iterable[tuple[str, str]], Iterable[tuple[str, str]]]]

_KEY = "_files"


@dataclass(frozen=True)
class Role:
    """One argument that names a file: its ``dest``, the ``label`` shown (``--output``, ``model``), whether it
    is read (``input``) or written (``output``), for an output whether it is a ``file`` or a ``folder``, and
    ``path``: the file a value names, when the value is more than a path (None: not a file)."""

    dest: str
    label: str
    role: str
    kind: str = "file"
    path: Callable[[str], str | None] | None = None


def _roles(parser: argparse.ArgumentParser) -> list:
    roles = parser.get_default(_KEY)
    if roles is None:
        roles = []
        parser.set_defaults(**{_KEY: roles})
    return roles


def _label(action: argparse.Action) -> str:
    longs = [s for s in action.option_strings if s.startswith("--")]
    return longs[0] if longs else (action.option_strings[0] if action.option_strings else action.dest)


def input_argument(parser: argparse.ArgumentParser, *flags: str, path: Callable[[str], str | None] | None = None,
                   **kwargs) -> argparse.Action:
    """``parser.add_argument(*flags, **kwargs)`` for an argument that names a file the command reads; ``path``
    maps a value to the file it names when the value is more than a path (``FILE.py:NAME``)."""
    action = parser.add_argument(*flags, **kwargs)
    _roles(parser).append(Role(action.dest, _label(action), "input", path=path))
    return action


def output_argument(parser: argparse.ArgumentParser, *flags: str, kind: str = "file", **kwargs) -> argparse.Action:
    """``parser.add_argument(*flags, **kwargs)`` for an argument that names a file (or with ``kind="folder"``,
    a folder) the command writes."""
    if kind not in ("file", "folder"):
        raise ValueError(f"kind must be 'file' or 'folder', got {kind!r}")
    action = parser.add_argument(*flags, **kwargs)
    _roles(parser).append(Role(action.dest, _label(action), "output", kind))
    return action


def derived_files(parser: argparse.ArgumentParser, derive: Derived) -> None:
    """Declare files the command reads or writes that no argument names: ``derive(args)`` -> (inputs,
    outputs), each (label, path) pairs."""
    _roles(parser).append(derive)


def declared(parser: argparse.ArgumentParser) -> list[Role]:
    """The file arguments ``parser`` declared (empty when it declared none)."""
    return [r for r in (parser.get_default(_KEY) or []) if isinstance(r, Role)]


def files(args: argparse.Namespace) -> tuple[list[tuple[str, str]], list[tuple[str, str, str]]]:
    """(inputs as (label, path), outputs as (label, path, kind)) of parsed ``args``, derived files included."""
    inputs: list[tuple[str, str]] = []
    outputs: list[tuple[str, str, str]] = []
    for r in getattr(args, _KEY, None) or []:
        if isinstance(r, Role):
            value = getattr(args, r.dest, None)
            values = value if isinstance(value, list) else [value]
            for v in values:
                if v is not None and r.path is not None:
                    v = _derived(r.path, v)
                if v is None:
                    continue
                if r.role == "input":
                    inputs.append((r.label, os.fspath(v)))
                else:
                    outputs.append((r.label, os.fspath(v), r.kind))
        else:
            more_in, more_out = _derived(r, args) or ((), ())
            inputs += [(label, os.fspath(p)) for label, p in more_in if p is not None]
            outputs += [(label, os.fspath(p), "file") for label, p in more_out if p is not None]
    return inputs, outputs


def _derived(derive: Callable, value):
    """``derive(value)``; None when it fails (a path it cannot read: the command itself says what is wrong)."""
    try:
        return derive(value)
    except Exception:  # noqa: BLE001 (a derived file is a courtesy of the check, never its failure)
        return None


def _identity(path: str) -> tuple:
    """What makes two paths the same file: (device, inode) of an existing file, else its resolved path."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return ("path", os.path.realpath(os.path.abspath(path)))
    return ("inode", st.st_dev, st.st_ino)


def _is_device(path: str) -> bool:
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


def _inside(path: str, folder: str) -> bool:
    """Whether ``path`` resolves to something inside ``folder`` (resolved too)."""
    p, f = os.path.realpath(os.path.abspath(path)), os.path.realpath(os.path.abspath(folder))
    return p != f and p.startswith(f.rstrip(os.sep) + os.sep)


def _shown(label: str, path: str) -> str:
    return f"{label} '{path}'" if label.startswith("-") else f"the {label} '{path}'"


def check_files(args: argparse.Namespace) -> None:
    """Refuse (one-line :class:`CliIOError`) an output that is one of the inputs, or inside an output folder, or
    the same file as another output (see the module docstring)."""
    inputs, outputs = files(args)
    inputs = [(label, p) for label, p in inputs if p != "-"]
    if sum(1 for _, p, _ in outputs if p == "-") > 1:
        flags = " and ".join(label for label, p, _ in outputs if p == "-")
        raise CliIOError(f"{flags} cannot both be standard output ('-'); give one of them a file name")
    outputs = [(label, p, kind) for label, p, kind in outputs if p != "-" and not _is_device(p)]
    ids = {}
    for label, p in inputs:
        ids.setdefault(_identity(p), (label, p))
    seen: dict[tuple, tuple[str, str]] = {}
    for label, p, kind in outputs:
        key = _identity(p)
        if key in ids:
            what, source = ids[key]
            also = "" if os.path.normpath(source) == os.path.normpath(p) else f" '{source}'"
            raise CliIOError(f"{label} '{p}' is the {what} file itself{also}: an output may not replace an input of "
                             "the same run, --force or not; write it to another file")
        if kind == "folder":
            for what, source in inputs:
                if _inside(source, p):
                    raise CliIOError(f"{_shown(label, p)} holds {_shown(what, source)}: the output folder is "
                                     "replaced whole, so an input may not be inside it; write it elsewhere")
        if key in seen:
            other = seen[key]
            raise CliIOError(f"{_shown(label, p)} and {_shown(*other)} are the same file: each output needs a "
                             "file of its own")
        seen[key] = (label, p)

"""The files a model reads, found and checked to be regular files before anything opens them.

MuJoCo's parser opens every ``<include file="...">`` (and the asset files: meshes, height fields,
textures, skins) itself; a FIFO among them would block it forever, a folder or a device would give a
confusing error. :func:`model_files` walks the include tree without MuJoCo: each file is checked with
:func:`os.stat` to be a regular file *before* it is opened (:func:`regular_file`), then read with the
standard XML parser to find its own includes. Include paths are relative to the folder of the main
file (MuJoCo's rule); asset paths to ``<compiler meshdir / texturedir / assetdir>`` under it, and an
asset that is not found is left to MuJoCo (which says so). A file that cannot be parsed as XML is left
to MuJoCo too: this walk refuses only what must not be opened.
"""

from __future__ import annotations

import os
import stat
import xml.etree.ElementTree as ET
from pathlib import Path

from closed_loop.errors import MechanismError

#: asset elements with a ``file`` attribute, and the compiler folder their paths are relative to
_ASSETS = {"mesh": "meshdir", "hfield": "meshdir", "skin": "meshdir", "texture": "texturedir"}


def regular_file(path: str | os.PathLike, what: str) -> Path:
    """``path`` if it is a regular file (a link to one is followed), checked without opening it; else a
    one-line :class:`MechanismError` (missing, a folder, a FIFO, a device)."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise MechanismError(f"cannot read {what} '{path}': {exc.strerror or exc}") from None
    if stat.S_ISREG(mode):
        return path
    kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(mode)
            else "not a regular file")
    raise MechanismError(f"{what} '{path}' is {kind}; give a regular file")


def _parse(path: Path) -> ET.Element | None:
    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError, UnicodeError, ValueError):
        return None  # MuJoCo says what is wrong with it


def model_files(path: str | os.PathLike, strict: bool = True) -> list[Path]:
    """Every file the MJCF file ``path`` reads that exists: the file itself, its ``<include>`` tree and the
    asset files found (each once, in the order met). With ``strict`` a file that is not a regular file is a
    one-line :class:`MechanismError` naming the file that refers to it; without, it is left out (and not
    opened)."""
    root_path = Path(path)
    base = root_path.parent
    found: list[Path] = []
    seen: set[str] = set()
    dirs = {"meshdir": "", "texturedir": "", "assetdir": ""}

    def check(p: Path, what: str) -> bool:
        try:
            regular_file(p, what)
        except MechanismError:
            if strict:
                raise
            return False
        return True

    def visit(p: Path, what: str) -> None:
        key = os.path.realpath(p)
        if key in seen:
            return
        seen.add(key)
        if not check(p, what):
            return
        found.append(p)
        root = _parse(p)
        if root is None:
            return
        for element in root.iter():
            if element.tag == "compiler":
                for name in dirs:
                    if element.get(name) is not None:
                        dirs[name] = element.get(name, "")
            elif element.tag == "include" and element.get("file"):
                child = base / element.get("file", "")
                if child.exists() or child.is_symlink():  # a missing one: MuJoCo says so
                    visit(child, f"MJCF file '{p}': <include> file")
        for element in root.iter():
            if element.tag in _ASSETS and element.get("file"):
                folder = dirs[_ASSETS[element.tag]] or dirs["assetdir"]
                asset = base / folder / element.get("file", "")
                if (asset.exists() or asset.is_symlink()) and os.path.realpath(asset) not in seen:
                    seen.add(os.path.realpath(asset))
                    if check(asset, f"MJCF file '{p}': <{element.tag}> file"):
                        found.append(asset)

    visit(root_path, "MJCF file")
    return found

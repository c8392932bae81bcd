"""Pages under ``docs/notes/`` are written by others while the site is built: a warning in one of them is printed,
not counted, so that a broken note page cannot fail the build (``-W``) of every other page.

The ``Notes`` section of the site globs ``notes/*``; a page landing there appears without an edit. Warnings
located in a note page (a broken link, a bad heading level, a MyST error) are written to the warning stream
prefixed ``note page (not counted):``; every other page stays nitpicky and warning-free.
"""

from __future__ import annotations

import logging

from sphinx.util.logging import NAMESPACE

PREFIX = "note page (not counted): "


def _where(location) -> str:
    if location is None:
        return ""
    if isinstance(location, tuple):
        location = location[0]
    if isinstance(location, str):
        return location
    return str(getattr(location, "source", "") or "")


def is_note(record: logging.LogRecord) -> bool:
    if getattr(record, "subtype", "") == "empty_glob" and any(str(a).startswith("notes/") for a in record.args or ()):
        return True  # no note page yet (Sphinx gives this warning no type that suppress_warnings could name)
    where = _where(getattr(record, "location", None)).replace("\\", "/")
    if where.startswith("notes/") or "/docs/notes/" in where:
        return True
    return "/docs/notes/" in str(record.msg).replace("\\", "/")


class NotesFilter(logging.Filter):
    def __init__(self, handler: logging.StreamHandler):
        super().__init__()
        self.handler = handler

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING or not is_note(record):
            return True
        try:
            message = record.msg % record.args if record.args else str(record.msg)
        except (TypeError, ValueError):
            message = str(record.msg)
        if getattr(record, "subtype", "") == "empty_glob":
            self.handler.stream.write("notes: no page under docs/notes/ yet (the Notes section is empty)\n")
            return False
        where = _where(getattr(record, "location", None))
        self.handler.stream.write(f"{PREFIX}{where}: {message}\n")
        return False


def setup(app):
    for handler in logging.getLogger(NAMESPACE).handlers:
        if handler.level >= logging.WARNING:  # the warning handler: first, before counting and raising
            handler.filters.insert(0, NotesFilter(handler))
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

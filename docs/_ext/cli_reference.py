"""The ``cli-flags`` directive: the flags of a command line, read from its argparse parser at build time.

Usage in a MyST page::

    ```{cli-flags} closed_loop.cli.main:get_argument_parser
    ```

renders, for every sub-command in the parser's order, a section (in the page's table of contents) with what
it does, its usage line and a table of its arguments (flags, metavar, default, help), so the reference cannot
drift from ``--help``.
"""

from __future__ import annotations

import argparse
import importlib

from docutils import nodes
from docutils.parsers.rst import Directive, directives


def _parser(spec: str) -> argparse.ArgumentParser:
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)()


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _help_texts(parser: argparse.ArgumentParser) -> dict[str, str]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return {a.dest: a.help or "" for a in action._choices_actions}
    return {}


def _row(cells: list[str], literal_first: bool = True) -> nodes.row:
    row = nodes.row()
    for i, text in enumerate(cells):
        entry = nodes.entry()
        para = nodes.paragraph()
        para += nodes.literal(text=text) if (i < 2 and text) else nodes.Text(text)
        entry += para
        row += entry
    return row


def _table(parser: argparse.ArgumentParser) -> nodes.table:
    table = nodes.table(classes=["cli-flags"])
    group = nodes.tgroup(cols=4)
    table += group
    for width in (22, 18, 12, 48):
        group += nodes.colspec(colwidth=width)
    head = nodes.thead()
    group += head
    header = nodes.row()
    for text in ("argument", "value", "default", "meaning"):
        entry = nodes.entry()
        entry += nodes.paragraph(text=text)
        header += entry
    head += header
    body = nodes.tbody()
    group += body
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
            continue
        flags = ", ".join(action.option_strings) if action.option_strings else (action.metavar or action.dest)
        if action.option_strings and action.nargs != 0:
            value = action.metavar or action.dest.upper()
            value = " ".join(value) if isinstance(value, tuple) else value
        else:
            value = ""
        if action.required and action.option_strings:
            default = "required"
        elif not action.option_strings:
            default = "required" if action.nargs not in ("?", "*") else ""
        elif action.default in (None, False, argparse.SUPPRESS, []) or action.nargs == 0:
            default = ""
        else:
            default = str(action.default)
        help_text = (action.help or "").replace("%(default)s", str(action.default)).replace("%%", "%")
        if action.choices and not isinstance(action, argparse._SubParsersAction):
            help_text += f" (one of: {', '.join(map(str, action.choices))})"
        body += _row([flags, value, default, help_text])
    return table


class CliFlags(Directive):
    required_arguments = 1
    option_spec = {"only": directives.unchanged}

    def _section(self, ident: str, title: str, text: str | None, parser: argparse.ArgumentParser) -> nodes.section:
        """One command's section: its title (in the page's table of contents), what it does, usage, flags."""
        section = nodes.section(ids=[nodes.make_id(ident)], names=[nodes.fully_normalize_name(title)])
        section += nodes.title(text=title)
        if text:
            section += nodes.paragraph(text=text)
        usage = nodes.literal_block(text=parser.format_usage().strip())
        usage["language"] = "text"
        section += usage
        section += _table(parser)
        self.state.document.note_implicit_target(section, section)
        return section

    def run(self):
        spec = self.arguments[0]
        parser = _parser(spec)
        prog = parser.prog
        out: list[nodes.Node] = []
        out.append(self._section(f"{prog}-global-flags", f"{prog} (global flags)", None, parser))
        helps = _help_texts(parser)
        only = set(self.options["only"].split(",")) if "only" in self.options else None
        for name, sub in _subcommands(parser).items():
            if only and name not in only:
                continue
            out.append(self._section(f"{prog}-{name}", f"{prog} {name}", helps.get(name), sub))
        return out


def setup(app):
    app.add_directive("cli-flags", CliFlags)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

"""The documentation cannot drift from the code: the site builds with no warning (nitpicky, every internal link
checked), every flag of both command lines' ``--help`` is in its reference page, the README is a front page of
at most 300 lines whose accuracy figures are those ``pps3 reproduce`` writes, and the code of the pages runs.

Code blocks of the pages (``docs/**/*.md`` but the API and ``docs/notes/``, and the README) run as follows, one
session per page, from the repository's root (or, for a page that writes files, from a scratch folder holding
them):

- ``python``: executed, in order, in one namespace per page; zero-argument ``test_*`` functions it defines are
  called;
- ``pycon``: run as a doctest in that namespace (ELLIPSIS, NORMALIZE_WHITESPACE);
- ``console``: each ``$ COMMAND`` runs in one bash session per page, and the lines after it are compared with what
  it prints (stdout and stderr, progress lines left out) as a doctest compares (``...`` matches anything);
- a ``{code-block}`` with a ``:caption: NAME`` is written to the scratch folder as the file NAME first;
- ``bash``, ``text`` and the others are shown, not run.
"""

from __future__ import annotations

import doctest
import html
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
FENCE = re.compile(r"^(?P<fence>`{3,})(?P<info>[^`]*)$")
PROGRESS = re.compile(r"(\d+ %|still running, \d+ s\)|still working, \d+ s so far)$")
FLAG = re.compile(r"(?<![\w-])(--?[A-Za-z][\w-]*)")
BROKEN_NOTE = """## A note page written in a hurry

It links to [a page that does not exist](nowhere.md) and to {py:func}`closed_loop.no_such_function`.
"""


# ------------------------------------------------------------------ the build


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built from a copy of docs/ with a broken page added under notes/ (it must not fail the build)."""
    work = tmp_path_factory.mktemp("site")
    source = work / "docs"
    shutil.copytree(DOCS, source, ignore=shutil.ignore_patterns("generated", "_build", "__pycache__"))
    (source / "notes").mkdir(exist_ok=True)
    (source / "notes" / "zz-broken-test-page.md").write_text(BROKEN_NOTE)
    out = work / "html"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-b", "html", "-n", "-W", "--keep-going", "-q",
                           str(source), str(out)], capture_output=True, text=True, timeout=900, cwd=ROOT)
    return proc, out


def test_the_site_builds_with_no_warning(site):
    proc, out = site
    counted = [line for line in proc.stderr.splitlines() if line and not line.startswith("note page (not counted)")
               and not line.startswith("notes: no page under docs/notes/ yet")]
    assert proc.returncode == 0 and not counted, proc.stderr[-4000:]
    for page in ("index", "getting-started", "tutorials/cross-check-mjcf", "tutorials/own-closed-form",
                 "tutorials/pytest", "tutorials/pps3-reproduction", "tutorials/simulate-and-view",
                 "reference/pps3-cli", "reference/closed-loop-cli", "reference/csv", "reference/sidecar",
                 "reference/mjcf", "reference/engines", "reference/compare", "reference/compare-json",
                 "results", "table1-reading", "api/index", "api/generated/closed_loop", "api/generated/closed_loop.compare",
                 "api/generated/pps3_pin.closed_form", "api/generated/comparisons.report"):
        assert (out / f"{page}.html").is_file(), page


def test_a_broken_note_page_appears_and_does_not_fail_the_build(site):
    proc, out = site
    assert (out / "notes" / "zz-broken-test-page.html").is_file()
    assert 'href="notes/zz-broken-test-page.html"' in (out / "index.html").read_text()
    notes = [line for line in proc.stderr.splitlines() if line.startswith("note page (not counted)")]
    assert notes and all("zz-broken-test-page" in line for line in notes), proc.stderr[-2000:]


def test_the_docstrings_maths_renders(site):
    _, out = site
    page = (out / "api" / "generated" / "pps3_pin.closed_form.html").read_text()
    assert 'class="math notranslate nohighlight"' in page and "mathjax" in page.lower()
    assert 'id="module-pps3_pin.closed_form.quasi"' in page  # every module of the package, found by walking it
    testing = (out / "api" / "generated" / "closed_loop.html").read_text()
    assert 'id="closed_loop.testing.assert_cross_check"' in testing


def _sections(page: str, prog: str) -> dict[str, str]:
    """Text of each command's section of a generated flag reference, by command name."""
    parts = re.split(r'<section id="((?:pps3|closed-loop)-[\w-]+)">', page)
    out = {}
    for ident, body in zip(parts[1::2], parts[2::2]):
        text = html.unescape(re.sub(r"<[^>]+>", " ", body))
        out[ident.removeprefix(re.sub(r"\W", "-", prog) + "-")] = text
    return out


def help_flags(text: str) -> set[str]:
    """The option strings of an argparse ``--help``: the flags that start a line of its option list."""
    flags = set()
    for line in text.split("options:", 1)[-1].splitlines():
        m = re.match(r"^ {2,4}(-[^ ].*?)(?: {2,}|$)", line)
        if m:
            flags |= set(FLAG.findall(m.group(1)))
    return flags


@pytest.mark.parametrize("prog, module", [("pps3", "comparisons.cli.main"), ("closed-loop", "closed_loop.cli.main")])
def test_every_flag_of_help_is_in_the_reference(site, prog, module, capsys):
    import importlib

    _, out = site
    page = (out / "reference" / f"{'pps3' if prog == 'pps3' else 'closed-loop'}-cli.html").read_text()
    sections = _sections(page, prog)
    main = importlib.import_module(module).main
    parser = importlib.import_module(module).get_argument_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    assert set(action.choices) <= set(sections), set(action.choices) - set(sections)
    for command in action.choices:
        try:
            code = main([command, "--help"])
        except SystemExit as exc:
            code = exc.code
        assert code == 0, command
        flags = help_flags(capsys.readouterr().out) - {"-h", "--help"}
        assert flags, command
        text = sections[command]
        missing = [f for f in sorted(flags) if not re.search(rf"(?<![\w-]){re.escape(f)}(?![\w-])", text)]
        assert not missing, (command, missing)


# ------------------------------------------------------------------ the README and the figures


def test_the_readme_is_a_front_page():
    text = README.read_text()
    assert len(text.splitlines()) <= 300
    for needed in ("scripts/run", "scripts/test", "closed-loop", "pps3", "scripts/docs", "build/docs"):
        assert needed in text, needed


def test_the_readmes_links_lead_to_pages_and_sections_of_the_site(site):
    _, out = site
    links = re.findall(r"\]\(([^)#\s]+)(#[\w-]+)?\)", README.read_text())
    assert len(links) > 20
    for target, anchor in links:
        if "://" in target:
            continue
        assert (ROOT / target).exists(), target
        if target.startswith("docs/") and target.endswith(".md") and anchor:
            page = (out / target.removeprefix("docs/")).with_suffix(".html").read_text()
            assert f'id="{anchor[1:]}"' in page, (target, anchor)


def test_the_figures_are_those_pps3_reproduce_writes_and_the_readme_quotes_them():
    from comparisons.report.readme_figures import readme_figures

    summary = json.loads((DOCS / "results" / "summary.json").read_text())
    figures = (DOCS / "results" / "readme-figures.md").read_text()
    assert readme_figures(summary) == figures  # the file is the command's output for that summary
    paragraphs = [p for p in figures.split("\n\n") if p.startswith("**")]
    readme = README.read_text()
    quoted = [p for p in paragraphs if p.split("**")[1] in readme]
    assert quoted and quoted[0].startswith("**The three engines agree to round-off**")
    for p in quoted:
        assert p.strip() in readme, p[:80]
    results = (DOCS / "results.md").read_text()
    assert "```{include} results/readme-figures.md" in results


# ------------------------------------------------------------------ the code of the pages


def blocks(path: Path) -> list[tuple[str, str, dict[str, str], int]]:
    """(language, text, options, line) of each fenced code block of a MyST page."""
    lines = path.read_text().splitlines()
    out, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, info, start = m.group("fence"), m.group("info").strip(), i + 1
        body, i = [], i + 1
        while i < len(lines) and lines[i].rstrip() != fence:
            body.append(lines[i])
            i += 1
        i += 1
        options = {}
        directive = re.fullmatch(r"\{(code-block|code)\}\s*(\S*)", info)
        if directive:
            info = directive.group(2)
            while body and re.match(r"^:\w[\w-]*:", body[0]):
                key, _, value = body.pop(0)[1:].partition(":")
                options[key] = value.strip()
            if body and not body[0].strip():
                body.pop(0)
        elif info.startswith("{"):
            continue  # another directive (a toctree, the flag tables)
        out.append((info.split()[0] if info else "", "\n".join(body) + "\n", options, start))
    return out


def pages() -> list[Path]:
    found = [README] + sorted(p for p in DOCS.rglob("*.md") if not {"notes", "api", "_build"} & set(p.parts))
    return [p for p in found if any(lang in ("python", "pycon", "console") for lang, *_ in blocks(p))]


def _console(script: list[tuple[str, str, int]], cwd: Path, where: str) -> None:
    """Run the commands of a page's console blocks in one bash session and compare each one's output."""
    mark = "@@@ end of command @@@"
    lines = ["set +e", "exec 2>&1"]
    for command, _, _ in script:
        lines += [command, f"__status=$?; printf '\\n{mark}\\n'; (exit $__status)"]  # keep $? for the next
    env = dict(os.environ, PYTHONUNBUFFERED="1", COLUMNS="120",
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.run(["bash", "-c", "\n".join(lines)], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=600)
    outputs = proc.stdout.split(f"\n{mark}\n")
    checker = doctest.OutputChecker()
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    for (command, want, line), got in zip(script, outputs):
        got = "\n".join(x for x in got.splitlines() if not PROGRESS.search(x)).strip() + "\n"
        if not want.strip():  # a command shown without output is run, its output not compared
            continue
        assert checker.check_output(want, got, flags), f"{where} line {line}: $ {command}\nwanted:\n{want}\ngot:\n{got}"
    assert len(outputs) > len(script), proc.stdout[-2000:]


def _console_script(text: str, start: int) -> list[tuple[str, str, int]]:
    """(command, expected output, line) of each ``$ `` line of a console block (``\\`` continues a command)."""
    out: list[list] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("$ "):
            command, first = line[2:], start + i + 1
            while command.endswith("\\") and i + 1 < len(lines):
                i += 1
                command = command[:-1] + " " + lines[i].strip()
            out.append([command, "", first])
        elif out:
            out[-1][1] += line + "\n"
        i += 1
    return [tuple(x) for x in out]


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_the_code_of_the_page_runs(page, tmp_path):
    found = blocks(page)
    files = [(o["caption"], text) for lang, text, o, _ in found if "caption" in o]
    cwd = tmp_path if files else ROOT
    for name, text in files:
        (tmp_path / name).write_text(text)
    where = str(page.relative_to(ROOT))
    namespace: dict = {"__name__": f"docs_{page.stem.replace('-', '_')}"}
    script: list[tuple[str, str, int]] = []
    before = Path.cwd()
    os.chdir(cwd)
    try:
        for lang, text, _, line in found:
            if lang == "python":
                defined = set(namespace)
                exec(compile(text, f"{where}:{line}", "exec"), namespace)
                for name in sorted(set(namespace) - defined):
                    f = namespace[name]
                    code = getattr(f, "__code__", None)
                    if name.startswith("test_") and code is not None and code.co_argcount == 0:
                        f()
            elif lang == "pycon":
                test = doctest.DocTestParser().get_doctest(text, namespace, where, where, line)
                runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
                report: list[str] = []
                runner.run(test, out=report.append, clear_globs=False)
                assert runner.failures == 0, "".join(report)
            elif lang == "console":
                script += _console_script(text, line)
    finally:
        os.chdir(before)
    if script:
        _console(script, cwd, where)


def test_the_page_code_reader_sees_every_kind_of_block():
    page = Path(tempfile.mkdtemp()) / "page.md"
    page.write_text("```python\nx = 1\n```\n\n````{code-block} toml\n:caption: a.toml\n\nk = 1\n````\n\n"
                    "```{toctree}\nindex\n```\n\n```console\n$ echo a \\\n  b\na b\n$ true\n```\n")
    found = blocks(page)
    assert [(lang, o) for lang, _, o, _ in found] == [("python", {}), ("toml", {"caption": "a.toml"}), ("console", {})]
    assert found[1][1] == "k = 1\n"
    assert _console_script(found[2][1], found[2][3]) == [("echo a  b", "a b\n", 16), ("true", "", 19)]

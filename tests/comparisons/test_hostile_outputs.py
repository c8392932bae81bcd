"""Hostile outputs, table-driven over every command of both command lines (``closed-loop`` and ``pps3``).

One rule (:mod:`closed_loop.io.roles`, checked by :class:`closed_loop.io.cli.CommandLine`): no output of a
run may be one of its inputs, nor another of its outputs, whatever the spelling (the same path, ``./`` and
``..``, a symbolic link, a hard link), ``--force`` or not; an output folder may not hold an input. Each case
must end with status 2, one stderr line, and every input byte for byte intact.

:data:`TABLE` lists every command; the tests fail for a command of either parser that is missing from it or
that declares no input or no output, so that a new command cannot forget the rule.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from closed_loop.cli import main as closed_loop_cli
from closed_loop.io.roles import declared
from comparisons.cli import main as pps3_cli

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
PROGRAMS = {"closed-loop": closed_loop_cli, "pps3": pps3_cli}

#: per (program, command): the arguments of a run (placeholders {name} are input files of :func:`inputs`),
#: the input files it reads (names of :func:`inputs`, the derived ones too) and its output flags
TABLE = {
    ("closed-loop", "info"): (["{urdf}"], ["urdf", "sidecar"], ["--json"]),
    ("closed-loop", "inverse-dynamics"): (["{urdf}", "-i", "{csv}"], ["urdf", "sidecar", "csv"], ["-o"]),
    ("closed-loop", "forward-dynamics"): (["{urdf}", "--loops", "{loops}", "-i", "{csv}"], ["urdf", "loops", "csv"],
                                          ["-o"]),
    ("closed-loop", "compare"): (["{urdf}", "--model", "{user}:make"], ["urdf", "sidecar", "user"],
                                 ["-o", "--errors"]),
    ("closed-loop", "simulate"): (["{urdf}", "--forces", "{csv}", "--start", "{start}"],
                                  ["urdf", "sidecar", "csv", "start"], ["-o"]),
    ("closed-loop", "view"): (["{xml}", "--trajectory", "{csv}"], ["xml", "include", "csv"], ["-o"]),
    ("pps3", "params"): (["--params", "{params}"], ["params"], ["-o"]),
    ("pps3", "trajectory"): (["--params", "{params}"], ["params"], ["-o"]),
    ("pps3", "inverse-dynamics"): (["-i", "{csv}", "--params", "{params}"], ["csv", "params"], ["-o"]),
    ("pps3", "urdf"): (["--params", "{params}"], ["params"], ["-o"]),
    ("pps3", "compare"): (["--params", "{params}"], ["params"], ["--json"]),
    ("pps3", "reproduce"): (["--params", "{params}"], ["params"], []),  # a folder output: test_an_output_folder...
    ("pps3", "simulate"): (["--forces", "{csv}", "--start", "0,0,0,0,0,0", "--params", "{params}"], ["csv", "params"],
                           ["-o"]),
    ("pps3", "bench"): (["--params", "{params}"], ["params"], ["--json"]),
    ("pps3", "view"): (["--trajectory", "{csv}", "--params", "{params}"], ["csv", "params"], ["--html", "--table"]),
    ("pps3", "export-c"): (["--params", "{params}"], ["params"], []),  # a folder output
}
#: commands whose output is a folder, replaced whole
FOLDER_OUTPUTS = {("pps3", "reproduce"), ("pps3", "export-c")}
#: how an input is named on the output flag
SPELLINGS = ("same", "dot", "dotdot", "symlink", "hardlink")


def sub_commands(program: str) -> dict[str, argparse.ArgumentParser]:
    parser = PROGRAMS[program].get_argument_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def inputs(folder: Path) -> dict[str, Path]:
    """The input files of the table's runs, written into ``folder``."""
    files = {
        "urdf": FIXTURES / "closed_loop" / "fivebar.urdf",
        "sidecar": FIXTURES / "closed_loop" / "fivebar.loops.toml",
        "xml": FIXTURES / "mjcf" / "defaults.xml",
        "include": FIXTURES / "mjcf" / "defaults_part.xml",
    }
    out = {}
    for name, source in files.items():
        out[name] = folder / source.name
        out[name].write_bytes(source.read_bytes())
    out["loops"] = folder / "other.loops.toml"
    out["loops"].write_bytes(files["sidecar"].read_bytes())
    for name, text in (("csv", "t,q_motor_1,q_motor_2\n0,0,0\n"), ("start", "q_motor_1,q_motor_2\n0,0\n"),
                       ("user", "def make():\n    raise SystemExit('never called')\n"),
                       ("params", "# parameters: never read, the run is refused first\n")):
        out[name] = folder / {"user": "user.py", "params": "params.toml"}.get(name, f"{name}.csv")
        out[name].write_text(text)
    return out


def spelled(path: Path, how: str, folder: Path) -> str:
    """``path`` named another way (a link is made in ``folder``)."""
    if how == "same":
        return str(path)
    if how == "dot":
        return f"{path.parent}/./{path.name}"
    if how == "dotdot":
        return f"{path.parent}/../{path.parent.name}/{path.name}"
    link = folder / f"{how}_{path.name}"
    if how == "symlink":
        link.symlink_to(path)
    else:
        os.link(path, link)
    return str(link)


def run(program: str, argv: list[str], capfd) -> tuple[int, list[str]]:
    code = PROGRAMS[program].main(argv)
    _, err = capfd.readouterr()
    return code, [x for x in err.splitlines() if x.strip()]


def argv_of(program: str, command: str, files: dict[str, Path]) -> list[str]:
    base, _, _ = TABLE[(program, command)]
    return [command, *(a.format(**{k: str(v) for k, v in files.items()}) for a in base)]


def test_every_command_of_both_command_lines_declares_its_files_and_is_in_the_table():
    for program in PROGRAMS:
        for command, parser in sub_commands(program).items():
            assert (program, command) in TABLE, f"{program} {command}: add it to TABLE (its inputs and outputs)"
            roles = declared(parser)
            assert any(r.role == "output" for r in roles), f"{program} {command} declares no output"
            assert any(r.role == "input" for r in roles), f"{program} {command} declares no input"
            outputs = {r.dest for r in roles if r.role == "output"}
            flags = {a.dest: a.option_strings for a in parser._actions}
            listed = {dest for dest in outputs if set(flags[dest]) & set(TABLE[(program, command)][2])}
            if (program, command) not in FOLDER_OUTPUTS:
                assert listed == outputs, f"{program} {command}: every output flag is in TABLE"
            else:
                assert all(r.kind == "folder" for r in roles if r.role == "output")
    assert {(p, c) for p in PROGRAMS for c in sub_commands(p)} == set(TABLE)


def _cases():
    for (program, command), (_, reads, outs) in TABLE.items():
        for flag in outs:
            for source in reads:
                yield program, command, flag, source


@pytest.mark.parametrize("how", SPELLINGS)
@pytest.mark.parametrize("program, command, flag, source", list(_cases()))
def test_no_output_onto_an_input(tmp_path, capfd, program, command, flag, source, how):
    files = inputs(tmp_path)
    before = {p: p.read_bytes() for p in files.values()}
    others = [f for f in TABLE[(program, command)][2] if f != flag]
    argv = [*argv_of(program, command, files), flag, spelled(files[source], how, tmp_path), "--force"]
    for i, other in enumerate(others):
        argv += [other, str(tmp_path / f"other_output_{i}")]
    code, lines = run(program, argv, capfd)
    assert code == 2 and len(lines) == 1, (argv, lines)
    assert lines[0].startswith(f"{program} {command}: error: ") and "file itself" in lines[0], lines[0]
    assert {p: p.read_bytes() for p in files.values()} == before
    assert not any(tmp_path.glob("other_output_*"))


@pytest.mark.parametrize("how", ("same", "dot", "symlink"))
@pytest.mark.parametrize("program, command", [k for k, v in TABLE.items() if len(v[2]) > 1])
def test_no_two_outputs_onto_one_file(tmp_path, capfd, program, command, how):
    files = inputs(tmp_path)
    first, second = TABLE[(program, command)][2][:2]
    target = tmp_path / "result.out"
    name = {"same": str(target), "dot": f"{tmp_path}/./result.out"}.get(how)
    if how == "symlink":  # a link to a file that does not exist yet
        (tmp_path / "link.out").symlink_to(target)
        name = str(tmp_path / "link.out")
    argv = [*argv_of(program, command, files), first, str(target), second, name]
    code, lines = run(program, argv, capfd)
    assert code == 2 and len(lines) == 1 and "are the same file" in lines[0], lines
    assert not target.exists()
    code, lines = run(program, [*argv_of(program, command, files), first, "-", second, "-"], capfd)
    assert code == 2 and len(lines) == 1 and "standard output" in lines[0], lines


def test_the_sidecar_a_urdf_export_writes_is_no_input_either(tmp_path, capfd):
    params = tmp_path / "robot.loops.toml"
    params.write_text("# parameters\n")
    code, lines = run("pps3", ["urdf", "--params", str(params), "-o", str(tmp_path / "robot.urdf"), "--force"], capfd)
    assert code == 2 and len(lines) == 1 and "sidecar" in lines[0] and "--params file itself" in lines[0], lines
    assert params.read_text() == "# parameters\n" and not (tmp_path / "robot.urdf").exists()


@pytest.mark.parametrize("command", sorted(c for _, c in FOLDER_OUTPUTS))
def test_an_output_folder_may_not_hold_an_input(tmp_path, capfd, command):
    folder = tmp_path / "out"
    folder.mkdir()
    params = folder / "params.toml"
    params.write_text("# parameters\n")
    for name in (str(folder), f"{tmp_path}/./out", f"{folder}/../out"):
        code, lines = run("pps3", [command, "--params", str(params), "-o", name, "--force"], capfd)
        assert code == 2 and len(lines) == 1 and "holds --params" in lines[0], lines
        assert params.read_text() == "# parameters\n" and sorted(p.name for p in folder.iterdir()) == ["params.toml"]


def test_an_mjcf_include_is_an_input(tmp_path, capfd):
    files = inputs(tmp_path)
    before = files["include"].read_bytes()
    code, lines = run("closed-loop", ["info", str(files["xml"]), "--json", str(files["include"]), "--force"], capfd)
    assert code == 2 and len(lines) == 1 and "<include>" in lines[0] and "file itself" in lines[0], lines
    assert files["include"].read_bytes() == before

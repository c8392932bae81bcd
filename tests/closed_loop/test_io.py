"""closed_loop.io: atomic file writes, the folder swap and the streaming CSV reader/writer."""

import io
import os
import re
import sys

import numpy as np
import pytest

from closed_loop.io import CliIOError
from closed_loop.io.atomic import check_output, open_output, write_text
from closed_loop.io.csvstream import CsvReader, CsvWriter, read_all
from closed_loop.io.folder import build_aside


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# ------------------------------------------------------------------ atomic files
def test_write_creates_replaces_with_force_and_leaves_no_temporary(tmp_path):
    f = tmp_path / "out.txt"
    write_text(f, "one\n")
    assert f.read_text() == "one\n"
    with pytest.raises(CliIOError, match="exists; pass --force"):
        write_text(f, "two\n")
    write_text(f, "two\n", force=True)
    assert f.read_text() == "two\n" and leftovers(tmp_path) == []
    assert oct(f.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask():
    m = os.umask(0o022)
    os.umask(m)
    return m


def test_a_failure_inside_the_block_keeps_the_old_file(tmp_path):
    f = tmp_path / "out.txt"
    f.write_text("old")
    with pytest.raises(ZeroDivisionError), open_output(f, force=True) as fh:
        fh.write("half of the new")
        raise ZeroDivisionError
    assert f.read_text() == "old" and leftovers(tmp_path) == []


def test_no_overwrite_is_checked_again_at_the_rename(tmp_path):
    f = tmp_path / "out.txt"
    with pytest.raises(CliIOError, match="appeared while this command ran"), open_output(f) as fh:
        fh.write("new")
        f.write_text("someone else's")  # created during the run
    assert f.read_text() == "someone else's" and leftovers(tmp_path) == []


def test_dangling_link_refused_link_to_file_followed(tmp_path):
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "sub" / "target.csv")
    with pytest.raises(CliIOError, match="dangling symbolic link"):
        write_text(link, "x")
    assert not (tmp_path / "sub").exists()
    target = tmp_path / "real.csv"
    target.write_text("old")
    link.unlink()
    link.symlink_to(target)
    write_text(link, "new", force=True)
    assert link.is_symlink() and target.read_text() == "new"


@pytest.mark.parametrize("make, message", [
    (lambda d: d, "is a directory"),
    (lambda d: d / "missing" / "f.csv", "does not exist"),
    (lambda d: d / "file.txt" / "f.csv", "is not a folder"),
])
def test_bad_output_paths(tmp_path, make, message):
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(CliIOError, match=message):
        check_output(make(tmp_path), force=True)


def test_write_errors_are_one_line(tmp_path):
    with pytest.raises(CliIOError, match="no space left on the device") as exc:
        write_text("/dev/full", "x" * 100000)
    assert "\n" not in str(exc.value)
    if os.path.isdir("/proc/self"):  # a folder nobody (not even root) can create files in: refused up front
        with pytest.raises(CliIOError, match="cannot write '/proc/x.csv'"):
            check_output("/proc/x.csv", force=True)


def test_dash_is_standard_output(capsys):
    write_text("-", "to stdout\n")
    assert capsys.readouterr().out == "to stdout\n"


# ------------------------------------------------------------------ folder swap
def test_build_aside_swaps_the_whole_folder(tmp_path):
    dest = tmp_path / "results"
    dest.mkdir()
    (dest / "old_figure.png").write_text("k = 20 N/mm")
    (dest / "report.md").write_text("old report")
    with build_aside(dest) as build:
        assert build.parent == tmp_path and build != dest
        (build / "report.md").write_text("new report")
        assert (dest / "report.md").read_text() == "old report"  # untouched until complete
    assert sorted(p.name for p in dest.iterdir()) == ["report.md"]
    assert (dest / "report.md").read_text() == "new report" and leftovers(tmp_path) == []


def test_build_aside_failure_or_refusal_keeps_the_old_folder(tmp_path):
    dest = tmp_path / "results"
    dest.mkdir()
    (dest / "report.md").write_text("old")
    with pytest.raises(RuntimeError), build_aside(dest) as build:
        (build / "report.md").write_text("partial")
        raise RuntimeError
    with pytest.raises(CliIOError, match="filled by something else"), build_aside(dest, lambda p: False) as build:
        (build / "report.md").write_text("new")
    assert (dest / "report.md").read_text() == "old" and leftovers(tmp_path) == []


def test_build_aside_creates_a_new_folder(tmp_path):
    with build_aside(tmp_path / "new") as build:
        (build / "a").write_text("1")
    assert (tmp_path / "new" / "a").read_text() == "1"


# ------------------------------------------------------------------ CSV
def csv_file(tmp_path, text, name="in.csv", encoding="utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


def test_line_numbers_stay_right_after_a_quoted_newline(tmp_path):
    f = csv_file(tmp_path, 'note,a\n"two\nlines",1\n"x",2\n"y",oops\n')
    with pytest.raises(CliIOError, match="line 5: column 'a' is not a number: 'oops'"):
        read_all(f, ["a"])
    cols, lines = read_all(csv_file(tmp_path, 'note,a\n"two\nlines",1\n\n"x",2\n', "ok.csv"), ["a"])
    assert cols["a"].tolist() == [1.0, 2.0] and lines.tolist() == [2, 5]


def test_bom_crlf_blank_rows_and_extra_columns(tmp_path):
    f = csv_file(tmp_path, "\ufeffb,a,c\r\n1,2,x\r\n\r\n,,\r\n3,4,y\r\n")
    cols, lines = read_all(f, ["a"], optional=["b", "zz"])
    assert cols["a"].tolist() == [2.0, 4.0] and cols["b"].tolist() == [1.0, 3.0] and "zz" not in cols
    assert lines.tolist() == [2, 5]


@pytest.mark.parametrize("text, message", [
    ("", "is empty"),
    ("a,a\n1,2\n", "appears 2 times"),
    ("b\n1\n", "missing column 'a'"),
    ("a\n", "no data rows"),
    ("a,b\n1,2\n3\n", "line 3 has 1 cells, the header has 2"),
    ("a\n1\n1_0\n", "line 3: column 'a' is not a number: '1_0'"),
    ("a\n1\nnan\n", "line 3: column 'a' is nan (must be finite)"),
    ("a\n1\n-inf\n", "line 3: column 'a' is -inf"),
    ("a\n1\n0x10\n", "line 3: column 'a' is not a number"),
    ("a\n1\n2\n3\n 4 \n5\nfive\n", "line 7"),
])
def test_bad_tables_give_one_line(tmp_path, text, message):
    with pytest.raises(CliIOError, match=re.escape(message)) as exc:
        read_all(csv_file(tmp_path, text), ["a"])
    assert "\n" not in str(exc.value)


def test_not_utf8_names_the_line(tmp_path):
    f = tmp_path / "bin.csv"
    f.write_bytes(b"a\n1\n\xff\xfe\n")
    with pytest.raises(CliIOError, match="not UTF-8"):
        read_all(f, ["a"])


def test_chunks_give_the_same_rows_as_one_block_and_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    data = rng.normal(size=(3001, 3)) * 10.0 ** rng.integers(-300, 300, size=(3001, 3))
    f = tmp_path / "big.csv"
    with open(f, "w") as fh:
        CsvWriter(fh, ["x", "y", "z"]).write(data)
    whole, _ = read_all(f, ["z", "x"])
    with CsvReader(f, ["z", "x"], block_chars=1000) as r:
        chunks = list(r)
    assert len(chunks) > 10
    got = np.concatenate([c.data for c in chunks])
    np.testing.assert_array_equal(got, data[:, [2, 0]])  # bit for bit
    np.testing.assert_array_equal(whole["x"], data[:, 0])
    assert np.concatenate([c.lines for c in chunks]).tolist() == list(range(2, 3003))


def test_quoted_rows_are_chunked_too(tmp_path):
    body = "".join(f'"r{i}",{i}\n' for i in range(50))
    with CsvReader(csv_file(tmp_path, "n,a\n" + body), ["a"], chunk_rows=7) as r:
        chunks = list(r)
    assert max(len(c.lines) for c in chunks) == 7
    assert np.concatenate([c.data[:, 0] for c in chunks]).tolist() == list(range(50))


def test_dash_reads_standard_input(monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"a,b\n1,2\n3,4\n")))
    cols, lines = read_all("-", ["b"])
    assert cols["b"].tolist() == [2.0, 4.0] and lines.tolist() == [2, 3]


def test_line_numbers_stay_right_in_crlf_files_whatever_the_block_size(tmp_path):
    rows = ["t,a,b"] + [f"{i},{i * 0.5},{i * 2}" for i in range(1, 60)]
    rows[40] = "40,oops,3"  # line 41 of the file
    path = tmp_path / "crlf.csv"
    path.write_bytes(("\r\n".join(rows) + "\r\n").encode())
    for block in range(7, 200, 13):  # blocks that end between a \r and its \n, and others
        with pytest.raises(CliIOError, match=r"line 41\b"):
            with CsvReader(str(path), ["a", "b"], block_chars=block, chunk_rows=5) as reader:
                for _ in reader:
                    pass

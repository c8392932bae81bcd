"""Neutral command-line input/output: atomic file and folder writes, streaming CSV.

Nothing here knows any mechanism or imports the rest of :mod:`closed_loop`, so any
command line of the project can reuse it (``closed-loop`` and the others). Every failure is a :class:`CliIOError`
carrying one line, which a command line prints as is and exits with status 2.

- :mod:`closed_loop.io.cli`: :class:`~closed_loop.io.cli.CommandLine`, the one policy of both
  command lines (one error line and status 2, SIGINT / SIGTERM, closed standard streams, 141 for
  a reader that stops early), the one-line argument parser, progress fractions;
- :mod:`closed_loop.io.roles`: the files each command declares it reads and writes, and the one rule
  checked for every command (no output onto an input or onto another output, whatever the spelling);
- :mod:`closed_loop.io.atomic`: :func:`~closed_loop.io.atomic.check_output`,
  :func:`~closed_loop.io.atomic.check_input`, :func:`~closed_loop.io.atomic.open_output`
  (temporary file in the same folder, fsync, rename; ``-`` = standard output),
  :func:`~closed_loop.io.atomic.write_text`, and sets of files that appear together
  (:func:`~closed_loop.io.atomic.open_outputs`, :func:`~closed_loop.io.atomic.write_texts`);
- :mod:`closed_loop.io.temporaries`: hidden temporary names that fit NAME_MAX, registered so
  that a command ending on a signal leaves none;
- :mod:`closed_loop.io.folder`: :func:`~closed_loop.io.folder.build_aside` (a folder built beside its
  destination and swapped in when complete);
- :mod:`closed_loop.io.csvstream`: :class:`~closed_loop.io.csvstream.CsvReader` and
  :class:`~closed_loop.io.csvstream.CsvWriter`, chunked CSV with exact line numbers.
"""

from closed_loop.io.errors import CliIOError

__all__ = ["CliIOError"]

"""Neutral command-line input/output: atomic file and folder writes, streaming CSV.

Nothing here knows the 3PPS (no import of ``pps3_pin`` or ``closed_loop``), so any
command line of the project can reuse it. Every failure is a :class:`CliIOError`
carrying one line, which a command line prints as is and exits with status 2.

- :mod:`cli_io.atomic`: :func:`~cli_io.atomic.check_output`,
  :func:`~cli_io.atomic.open_output` (temporary file in the same folder, fsync,
  rename; ``-`` = standard output), :func:`~cli_io.atomic.write_text`;
- :mod:`cli_io.folder`: :func:`~cli_io.folder.build_aside` (a folder built beside its
  destination and swapped in when complete);
- :mod:`cli_io.csvstream`: :func:`~cli_io.csvstream.read_chunks` and
  :class:`~cli_io.csvstream.CsvWriter`, chunked CSV with exact line numbers.
"""

from .errors import CliIOError

__all__ = ["CliIOError"]

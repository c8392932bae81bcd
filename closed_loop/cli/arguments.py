"""The arguments every ``closed-loop`` command that reads a model shares: MODEL and ``--loops``, and the files
they read (declared to :mod:`closed_loop.io.roles`, so that no output of a run can be one of them)."""

from __future__ import annotations

import argparse

from closed_loop.io.roles import derived_files, input_argument

MODEL_HELP = "a .urdf (sidecar NAME.loops.toml beside it unless --loops) or an MJCF .xml"


def model_files(args: argparse.Namespace) -> tuple[list[tuple[str, str]], list]:
    """The files MODEL reads that no flag names: the sidecar beside a URDF (without --loops), an MJCF file's
    ``<include>`` tree and asset files (a file that is not a regular file is left out, and not opened)."""
    model = str(args.model)
    if model.lower().endswith(".urdf"):
        return ([("--loops", model[: -len(".urdf")] + ".loops.toml")] if args.loops is None else []), []
    if model.lower().endswith(".xml"):
        from closed_loop.loaders.files import model_files as mjcf_files

        return [("MJCF <include> or asset", str(p)) for p in mjcf_files(model, strict=False)[1:]], []
    return [], []


def add_model_arguments(p: argparse.ArgumentParser) -> None:
    """MODEL and ``--loops``, both read, and the files MODEL reads (:func:`model_files`)."""
    input_argument(p, "model", metavar="MODEL", help=MODEL_HELP)
    input_argument(p, "--loops", metavar="FILE", help="the loop sidecar of a URDF model (TOML)")
    derived_files(p, model_files)

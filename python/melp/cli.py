"""The ``melp`` command: ``melp <command> ...`` is ``python -m melp.<command> ...``.

    melp --help                       # the commands, and which are installed
    melp bench slip --json            # = python -m melp.bench slip --json
    python -m melp bench rollout      # the same without the console script

Rules that matter:

* A command is the module ``melp.<command>`` (a package runs its
  ``__main__``); :func:`main` runs it with :func:`runpy.run_module` exactly as
  ``python -m`` would (``sys.argv`` is the module's path and the rest of the
  arguments; a package without ``__main__`` is run as ``main(argv)``). A new command needs
  only its module and a line in :data:`COMMANDS`.
* A command whose module is not installed is one line on stderr and exit
  code 2, as is an unknown command. Errors inside a command are its own.
* :class:`ArgumentParser` is ``argparse`` with a user error as one line on
  stderr and exit code 2 (no usage dump, no traceback), for the commands'
  own parsers.
"""

from __future__ import annotations

import argparse
import importlib.util
import runpy
import sys

#: Command name -> what it does (``melp --help`` lists them in this order).
COMMANDS = {
    "train": "train a policy with ARS (python -m melp.train)",
    "eval": "evaluate a policy over episodes (python -m melp.eval)",
    "play": "watch or record a policy (python -m melp.play)",
    "bench": "benchmarks: baseline and MELP's code in one run (python -m melp.bench)",
}


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose user errors are one line on stderr, exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def installed(command: str) -> bool:
    """Whether ``melp.<command>`` exists (found without importing it)."""
    return importlib.util.find_spec(f"melp.{command}") is not None


def _run(command: str, args: list[str]) -> None:
    """Runs ``melp.<command>`` as ``python -m`` would; a package without a
    ``__main__`` module is run through its ``main(argv)``."""
    name = f"melp.{command}"
    is_package = importlib.util.find_spec(name).submodule_search_locations is not None
    if is_package and importlib.util.find_spec(f"{name}.__main__") is None:
        main = getattr(importlib.import_module(name), "main", None)
        if main is None:
            raise SystemExit(f"melp: error: {name} has neither __main__ nor main()")
        raise SystemExit(main(args))
    runpy.run_module(name, run_name="__main__", alter_sys=True)


def _usage() -> str:
    lines = ["usage: melp <command> [options]   (melp <command> --help for its options)", ""]
    lines.append("commands:")
    for command, summary in COMMANDS.items():
        missing = "" if installed(command) else "  [not installed in this version]"
        lines.append(f"  {command:<7} {summary}{missing}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Runs ``melp <command> [args...]``; returns the exit code."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args[:1] in (["-h"], ["--help"]):
        print(_usage())
        return 0
    if not args:
        print(f"melp: error: give a command: {', '.join(COMMANDS)} (see --help)", file=sys.stderr)
        return 2
    command, rest = args[0], args[1:]
    if command not in COMMANDS:
        print(
            f"melp: error: unknown command {command!r}; choose from {', '.join(COMMANDS)}",
            file=sys.stderr,
        )
        return 2
    if not installed(command):
        print(
            f"melp: error: command {command!r} is not available in this version "
            f"(no module melp.{command})",
            file=sys.stderr,
        )
        return 2
    saved_argv = sys.argv
    sys.argv = [f"melp {command}", *rest]  # runpy replaces [0] with the module's path
    try:
        _run(command, rest)
    except SystemExit as exit_:
        code = exit_.code
        if code is None or isinstance(code, int):
            return code or 0
        print(code, file=sys.stderr)  # sys.exit("message")
        return 2 if str(code).startswith("melp: error:") else 1
    finally:
        sys.argv = saved_argv
    return 0

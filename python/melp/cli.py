"""The ``melp`` command: ``melp <command> ...`` is ``python -m melp.<command> ...``.

    melp --help                       # the commands, and which are installed
    melp bench slip --json            # = python -m melp.bench slip --json
    python -m melp bench rollout      # the same without the console script

Rules that matter:

* A command is the module ``melp.<command>`` (a package runs its
  ``__main__``); :func:`main` runs it with :func:`runpy.run_module` exactly as
  ``python -m`` would, with ``sys.argv[0]`` set to ``"melp <command>"``. A new
  command needs only its module and a line in :data:`COMMANDS`.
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
    """Whether ``melp.<command>`` can be imported (without importing it)."""
    return importlib.util.find_spec(f"melp.{command}") is not None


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
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0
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
    sys.argv = [f"melp {command}", *rest]
    try:
        runpy.run_module(f"melp.{command}", run_name="__main__", alter_sys=True)
    except SystemExit as exit_:
        code = exit_.code
        if code is None or isinstance(code, int):
            return code or 0
        print(code, file=sys.stderr)  # sys.exit("message")
        return 1
    finally:
        sys.argv = saved_argv
    return 0

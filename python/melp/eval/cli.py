"""What the command lines ``melp.eval`` and ``melp.play`` share: user errors
are one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

import argparse
import sys


def one_line(error: BaseException) -> str:
    """The error's message on one line (MuJoCo's XML errors span several)."""
    return " ".join(str(error).split()) or type(error).__name__


def user_error(prog: str, error: BaseException | str) -> int:
    """Prints ``prog: error: ...`` on one line to stderr; returns the exit code 2."""
    message = error if isinstance(error, str) else one_line(error)
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one line and exit code 2 (no usage block)."""

    def error(self, message: str) -> None:
        raise SystemExit(user_error(self.prog.split()[-1], message))

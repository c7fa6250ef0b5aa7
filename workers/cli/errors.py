"""Command-line errors: one line on stderr, exit status 2, nothing changed."""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

USAGE_ERROR = 2


class CliError(Exception):
    """A user error the CLI reports as one line with exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (``simknot train: error: ...``)."""

    def error(self, message: str) -> NoReturn:
        """Print ``message`` on one line and exit with status 2."""
        fail(f"{self.prog}: error: {message}")


def fail(message: str) -> NoReturn:
    """Print a one-line error and exit with status 2."""
    print(" ".join(message.split()), file=sys.stderr)
    sys.exit(USAGE_ERROR)

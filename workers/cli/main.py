"""The ``simknot`` command line."""

from __future__ import annotations

import os
from collections.abc import Sequence

from workers.cli import (
    align,
    experiment,
    export,
    kb,
    lifelong,
    remote,
    service_commands,
    train,
    transfer,
)
from workers.cli.errors import CliError, OneLineParser, fail
from workers.core.envs.registry import import_env_modules_from_environ


def build_parser() -> OneLineParser:
    """The ``simknot`` parser with every subcommand."""
    parser = OneLineParser(
        prog="simknot",
        description="SimKnoT: lifelong cross-domain reinforcement learning.",
    )
    commands = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser
    )
    train.add_parser(commands)
    align.add_parsers(commands)
    transfer.add_parser(commands)
    kb.add_parser(commands)
    lifelong.add_parser(commands)
    experiment.add_parser(commands)
    service_commands.add_parsers(commands)
    remote.add_parsers(commands)
    export.add_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``simknot`` console script."""
    args = build_parser().parse_args(argv)
    try:
        import_env_modules_from_environ(os.environ)
    except ImportError as exc:
        fail(f"simknot {args.command}: error: {exc}")
    try:
        result: int = args.handler(args)
    except CliError as exc:
        fail(f"simknot {args.command}: error: {exc}")
    return result


if __name__ == "__main__":
    raise SystemExit(main())

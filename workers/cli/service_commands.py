"""``simknot api`` and ``simknot migrate``: the service side of the command line.

The service runs in its own process and never imports ``workers``; these commands only start
it (importing ``service`` lazily, so the other commands do not pay for it).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from contract.jobs import QUEUE_NAMES
from workers.cli.arguments import positive
from workers.cli.errors import CliError


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port {port} is outside 1-65535")
    return port


def add_data_dir(parser: argparse.ArgumentParser) -> None:
    """``--data-dir`` (embedded database, broker, artifacts and token files)."""
    parser.add_argument(
        "--data-dir",
        type=Path,
        default=None,
        help="where the embedded SQLite database, broker, artifacts and tokens live "
        "(default: $SIMKNOT_DATA_DIR or ./data)",
    )


def add_parsers(commands: Any) -> None:
    """Register ``serve``, ``api``, ``worker``, ``migrate`` and ``token``."""
    for add in (_add_serve, _add_worker, _add_api, _add_migrate, _add_token):
        add(commands)


def _add_serve(commands: Any) -> None:
    """``serve``: the API and one worker (the embedded default)."""
    serve = commands.add_parser(
        "serve",
        help="start the API and one Celery worker (the embedded default: nothing else needed)",
        description="Apply migrations, create the tokens on first start, serve the API and "
        "run one worker beside it: SQLite database, SQLite broker and local artifacts under "
        "--data-dir, or PostgreSQL/Redis with SIMKNOT_DATABASE_URL/SIMKNOT_BROKER_URL.",
    )
    add_data_dir(serve)
    serve.add_argument("--host", default="127.0.0.1", help="interface to listen on")
    serve.add_argument("--port", type=_port, default=8000, help="port to listen on")
    serve.add_argument("--concurrency", type=positive, default=1, help="worker processes")
    serve.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    serve.set_defaults(handler=run_serve)


def _add_worker(commands: Any) -> None:
    """``worker``: a Celery worker."""
    worker = commands.add_parser(
        "worker",
        help="run a Celery worker that executes jobs (add more to go faster)",
        description="Consume jobs from the broker (SIMKNOT_BROKER_URL, else the SQLite broker "
        "under --data-dir) and run them, reporting to the service at --api-url with the "
        "worker token (SIMKNOT_WORKER_TOKEN, else <data-dir>/worker-token).",
    )
    add_data_dir(worker)
    worker.add_argument("--api-url", default=None, help="the service (default $SIMKNOT_API_URL)")
    worker.add_argument(
        "--queues",
        default=",".join(QUEUE_NAMES),
        help="comma-separated queues to consume (default: all)",
    )
    worker.add_argument("--concurrency", type=positive, default=1, help="processes")
    worker.add_argument(
        "--log-level", default="info", choices=["debug", "info", "warning", "error"]
    )
    worker.set_defaults(handler=run_worker)


def _add_api(commands: Any) -> None:
    """``api``: the REST service alone."""
    api = commands.add_parser(
        "api",
        help="start the REST service alone (embedded SQLite default, or $SIMKNOT_DATABASE_URL)",
        description="Apply migrations, create the user and worker tokens on first start "
        "(<data-dir>/api-token and <data-dir>/worker-token, mode 0600), and serve the API. "
        "PostgreSQL, Redis and S3 come from SIMKNOT_DATABASE_URL, SIMKNOT_BROKER_URL and "
        "SIMKNOT_ARTIFACT_URL.",
    )
    add_data_dir(api)
    api.add_argument("--host", default="127.0.0.1", help="interface to listen on")
    api.add_argument("--port", type=_port, default=8000, help="port to listen on")
    api.add_argument(
        "--workers",
        type=positive,
        default=1,
        help="API processes (each serves about one core's worth of requests; default 1)",
    )
    api.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    api.set_defaults(handler=run_api)


def _add_migrate(commands: Any) -> None:
    """``migrate``: apply the migrations."""
    migrate = commands.add_parser(
        "migrate",
        help="apply the database migrations (alembic upgrade head) and exit",
        description="Bring the configured database (SIMKNOT_DATABASE_URL, else the embedded "
        "SQLite file under --data-dir) to the newest schema revision.",
    )
    add_data_dir(migrate)
    migrate.set_defaults(handler=run_migrate)


def _add_token(commands: Any) -> None:
    """``token create|list|revoke``."""
    token = commands.add_parser(
        "token",
        help="create, list or revoke API tokens (user or worker)",
        description="Manage bearer tokens in the configured database. A new token's secret is "
        "printed once; only its hash is stored.",
    )
    actions = token.add_subparsers(
        dest="token_command", required=True, metavar="ACTION", parser_class=type(token)
    )
    create = actions.add_parser("create", help="create a token and print its secret once")
    create.add_argument("--role", choices=["user", "worker"], required=True)
    create.add_argument("--name", required=True, help="who or what uses it")
    add_data_dir(create)
    create.set_defaults(handler=run_token_create)
    listing = actions.add_parser("list", help="list tokens as JSON (no secrets)")
    add_data_dir(listing)
    listing.set_defaults(handler=run_token_list)
    revoke = actions.add_parser("revoke", help="revoke a token by id")
    revoke.add_argument("token_id", type=int)
    add_data_dir(revoke)
    revoke.set_defaults(handler=run_token_revoke)


def settings_for(args: argparse.Namespace) -> Any:
    """The service settings, with ``--data-dir`` over ``$SIMKNOT_DATA_DIR``."""
    from pydantic import ValidationError

    from service.settings import Settings

    try:
        settings = Settings()
    except ValidationError as exc:
        raise CliError(f"bad SIMKNOT_* setting: {exc.errors()[0]['msg']}") from exc
    if args.data_dir is not None:
        settings.data_dir = args.data_dir
    return settings


@contextlib.contextmanager
def database_errors() -> Iterator[None]:
    """Turn a database failure into the CLI's one-line error."""
    from sqlalchemy.exc import SQLAlchemyError

    try:
        yield
    except SQLAlchemyError as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CliError(f"cannot use the database: {reason}") from exc


def prepared_settings(args: argparse.Namespace) -> tuple[Any, dict[Any, Path | None]]:
    """Settings, with migrations applied and the tokens made; where each token is.

    Raises:
        CliError: the database fails, or a given token is empty, too short or unprintable.
    """
    from service.auth import TokenError
    from service.server import prepare

    settings = settings_for(args)
    try:
        with database_errors():
            where = prepare(settings)
    except TokenError as exc:
        raise CliError(str(exc)) from exc
    return settings, where


def run_migrate(args: argparse.Namespace) -> int:
    """Execute ``simknot migrate``."""
    from service.server import migrate

    settings = settings_for(args)
    with database_errors():
        before, after = migrate(settings)
    print(json.dumps({"database": _safe_url(settings), "from": before, "to": after}))
    return 0


def run_api(args: argparse.Namespace) -> int:
    """Execute ``simknot api``."""
    from service.server import run

    settings, where = prepared_settings(args)
    for role, path in where.items():
        source = (
            path
            if path is not None
            else f"${'SIMKNOT_API_TOKEN' if role == 'user' else 'SIMKNOT_WORKER_TOKEN'}"
        )
        print(f"simknot api: {role} token in {source}", flush=True)
    print(
        f"simknot api: serving http://{args.host}:{args.port} (docs at /docs), "
        f"database {_safe_url(settings)}",
        flush=True,
    )
    run(settings, args.host, args.port, args.log_level, args.workers)
    return 0


def _safe_url(settings: Any) -> str:
    from sqlalchemy.engine import make_url

    url: str = make_url(settings.resolved_database_url()).render_as_string(hide_password=True)
    return url


@contextlib.contextmanager
def _tokens(args: argparse.Namespace) -> Iterator[Any]:
    from service.server import migrate, token_store

    settings = settings_for(args)
    migrate(settings)
    tokens, close = token_store(settings)
    try:
        yield tokens
    finally:
        close()


def run_token_create(args: argparse.Namespace) -> int:
    """Execute ``simknot token create``."""
    with database_errors(), _tokens(args) as tokens:
        secret = tokens.create(args.name, args.role)
    print(json.dumps({"role": args.role, "name": args.name, "token": secret}))
    return 0


def run_token_list(args: argparse.Namespace) -> int:
    """Execute ``simknot token list``."""
    with database_errors(), _tokens(args) as tokens:
        print(json.dumps(tokens.describe(), indent=2))
    return 0


def run_token_revoke(args: argparse.Namespace) -> int:
    """Execute ``simknot token revoke``."""
    with database_errors(), _tokens(args) as tokens:
        found = tokens.revoke_id(args.token_id)
    if not found:
        raise CliError(f"there is no token {args.token_id}")
    print(json.dumps({"revoked": args.token_id}))
    return 0


def run_worker(args: argparse.Namespace) -> int:
    """Execute ``simknot worker``."""
    from pydantic import ValidationError

    from workers.celery_app import create_celery
    from workers.settings import WorkerSettings

    try:
        settings = WorkerSettings()
    except ValidationError as exc:
        raise CliError(f"bad SIMKNOT_* setting: {exc.errors()[0]['msg']}") from exc
    if args.data_dir is not None:
        settings.data_dir = args.data_dir
    if args.api_url is not None:
        settings.api_url = args.api_url
    queues = [q.strip() for q in args.queues.split(",") if q.strip()]
    unknown = sorted(set(queues) - set(QUEUE_NAMES))
    if not queues or unknown:
        raise CliError(f"unknown queues {unknown or queues}; use some of {', '.join(QUEUE_NAMES)}")
    try:
        settings.token()
    except RuntimeError as exc:
        raise CliError(str(exc)) from exc
    app = create_celery(settings)
    app.worker_main(
        [
            "worker",
            "--queues",
            ",".join(queues),
            "--concurrency",
            str(args.concurrency),
            "--pool",
            "prefork",
            "--loglevel",
            args.log_level.upper(),
            "--hostname",
            f"simknot-{os.getpid()}@%h",
            "--without-gossip",
            "--without-mingle",
            "--without-heartbeat",
        ]
    )
    return 0


WORKER_STOP_SECONDS = 3.0
"""How long ``serve`` gives its worker to exit before it kills it. A running job stops within
about a second of SIGTERM; Celery's own warm shutdown takes longer (about 5 s here: it sees
the signal between 2-second broker polls, then winds its pool down), and nothing is lost by
cutting it short: the stopped job reports nothing either way."""


def _die_with_parent() -> None:
    """In the worker child: get SIGKILL if ``serve`` dies, however it dies (Linux).

    SIGKILL, not SIGTERM: without ``serve`` there is no API either, so the worker's job can
    report nothing and a warm shutdown would only wait for it to end. Celery's pool
    processes die with their parent, and the service re-queues the job they ran.
    """
    import ctypes

    # Not Linux: no prctl, and the finally block of run_serve stops the worker on a clean exit.
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _stop_worker(worker: subprocess.Popen[bytes]) -> None:
    """SIGTERM to the worker's process group, then SIGKILL if it is still there.

    The group holds Celery's main process (which stops taking jobs) and its pool processes
    (one running a job stops it at its next stop check, within about a second, reporting
    nothing: see ``workers.celery_app``). The job stays ``running`` at the service until
    its missed heartbeats make the reaper re-queue it, as for a worker that died.
    """
    with contextlib.suppress(ProcessLookupError):
        os.killpg(worker.pid, signal.SIGTERM)
    try:
        worker.wait(timeout=WORKER_STOP_SECONDS)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(worker.pid, signal.SIGKILL)
        worker.wait()


def run_serve(args: argparse.Namespace) -> int:
    """Execute ``simknot serve``: the API in this process, one worker beside it.

    SIGTERM and SIGINT stop both: the API shuts down gracefully, then the worker within
    ``WORKER_STOP_SECONDS`` (see ``_stop_worker``).
    """
    import sys

    from service.server import run

    settings, where = prepared_settings(args)
    print(f"simknot serve: user token in {where['user'] or '$SIMKNOT_API_TOKEN'}", flush=True)
    local_host = "127.0.0.1" if args.host in ("0.0.0.0", "::") else args.host
    # uvicorn handles SIGTERM itself, then raises it again with the handler it found: the
    # default one would end this process before the worker is stopped; this one raises
    # KeyboardInterrupt, which uvicorn.run swallows as for Ctrl-C, so run() returns.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    worker = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "workers.cli.main",
            "worker",
            "--data-dir",
            str(settings.data_dir),
            "--api-url",
            f"http://{local_host}:{args.port}",
            "--concurrency",
            str(args.concurrency),
            "--log-level",
            "warning" if args.log_level == "info" else args.log_level,
        ],
        preexec_fn=_die_with_parent,
        start_new_session=True,  # a group of its own: serve signals it, and only serve
    )
    try:
        print(
            f"simknot serve: API on http://{args.host}:{args.port} (docs at /docs), "
            f"worker pid {worker.pid}, data in {settings.data_dir}",
            flush=True,
        )
        run(settings, args.host, args.port, args.log_level)
    except KeyboardInterrupt:  # a signal before or after uvicorn's own handling
        pass
    finally:
        for stopping in (signal.SIGTERM, signal.SIGINT):  # a second signal must not skip it
            signal.signal(stopping, signal.SIG_IGN)
        _stop_worker(worker)
    return 0

"""Work in a second interpreter: length-prefixed pickles over two pipes, no threads.

Small nets are overhead-bound, so the core parallelises by process, one torch thread each.
A :class:`ChildProcess` is ``python -m <module>`` in a fresh interpreter (no forked torch or
MuJoCo state, and nothing of the caller's ``__main__`` imported again, so a script without a
``__main__`` guard, a notebook or a Celery pool process can start one). Requests go to the
child's stdin and replies come back on a pipe of their own; the child's stdout and stderr
stay the caller's.

A frame is an 8-byte big-endian length, then a pickled ``(kind, payload)``. Only processes
this package starts write them, so unpickling them trusts nothing from outside.

The child side (:func:`serve`) stops on SIGTERM at its next stop check, and when its parent
is gone: a worker killed mid-step never leaves a child working on its own.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from workers.core.envs.registry import import_env_modules_from_environ

SOURCE_ROOT = Path(__file__).resolve().parents[2]
"""The folder that holds the ``workers`` package (a child imports it from there)."""
JOIN_SECONDS = 10.0
"""How long a stopped child gets to end by itself before it is killed."""
_HEADER_BYTES = 8


def frame(kind: str, payload: Any) -> bytes:
    """One frame's bytes."""
    body = pickle.dumps((kind, payload), protocol=pickle.HIGHEST_PROTOCOL)
    return len(body).to_bytes(_HEADER_BYTES, "big") + body


def write_frame(out: IO[bytes], kind: str, payload: Any) -> None:
    """Write one frame to a binary file and flush it."""
    out.write(frame(kind, payload))
    out.flush()


class Replies:
    """The child's end of the reply pipe: it never blocks the child's work.

    The parent reads only between its own pieces of work (a busy parent may not read for
    minutes), so frames the pipe cannot take yet wait in memory, and go out with the next
    frame or at :meth:`flush`; only :meth:`flush` blocks, and :func:`serve` calls it only
    when no request is queued (a child given several requests works through them all).
    """

    def __init__(self, fd: int) -> None:
        os.set_blocking(fd, False)
        self.fd = fd
        self.pending = bytearray()

    def send(self, kind: str, payload: Any) -> None:
        """Queue one frame and write what the pipe takes now."""
        self.pending += frame(kind, payload)
        self._write()

    def flush(self) -> None:
        """Wait until every queued frame is written.

        Raises:
            BrokenPipeError: the parent closed its end.
        """
        while self.pending:
            select.select([], [self.fd], [])
            self._write()

    def _write(self) -> None:
        while self.pending:
            try:
                written = os.write(self.fd, self.pending)
            except BlockingIOError:
                return
            del self.pending[:written]


def read_frames(buffer: bytearray) -> Iterator[tuple[str, Any]]:
    """The whole frames at the start of ``buffer``, removed from it as they are read."""
    while len(buffer) >= _HEADER_BYTES:
        length = int.from_bytes(buffer[:_HEADER_BYTES], "big")
        if len(buffer) < _HEADER_BYTES + length:
            return
        body = bytes(buffer[_HEADER_BYTES : _HEADER_BYTES + length])
        del buffer[: _HEADER_BYTES + length]
        yield pickle.loads(body)


class Requests:
    """The child's end of the request pipe: the next request, if one is queued or once it is."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buffer = bytearray()
        self.frames: list[tuple[str, Any]] = []
        self.ended = False

    def next(self, wait: bool) -> tuple[str, Any] | None:
        """The next request; ``None`` when none is queued (``wait=False``) or the pipe ended."""
        while not self.frames and not self.ended:
            if not wait and not select.select([self.fd], [], [], 0)[0]:
                break
            chunk = os.read(self.fd, 1 << 16)
            self.ended = not chunk
            self.buffer += chunk
            self.frames += read_frames(self.buffer)
        return self.frames.pop(0) if self.frames else None


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class ChildProcess:
    """``python -m module`` with a request pipe (its stdin) and a reply pipe."""

    def __init__(self, module: str) -> None:
        read_fd, write_fd = os.pipe()
        path = os.pathsep.join(filter(None, [str(SOURCE_ROOT), os.environ.get("PYTHONPATH")]))
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-m", module, str(write_fd), str(os.getpid())],
                stdin=subprocess.PIPE, pass_fds=(write_fd,), env={**os.environ, "PYTHONPATH": path},
            )  # fmt: skip
        finally:
            os.close(write_fd)
        os.set_blocking(read_fd, False)
        self.fd: int | None = read_fd
        self.ended = False
        """The reply pipe reached its end: the child sends nothing more."""
        self._buffer = bytearray()

    def send(self, kind: str, payload: Any) -> None:
        """A request to the child."""
        assert self.process.stdin is not None
        write_frame(self.process.stdin, kind, payload)

    def replies(self) -> list[tuple[str, Any]]:
        """The whole replies that arrived (never blocks)."""
        while self.fd is not None and not self.ended:
            try:
                chunk = os.read(self.fd, 1 << 16)
            except BlockingIOError:
                break
            if not chunk:
                self.ended = True
                break
            self._buffer += chunk
        return list(read_frames(self._buffer))

    def close(self) -> int:
        """Stop the child if it still runs (SIGTERM, then SIGKILL) and wait: its exit code.

        Twice is harmless.
        """
        if self.process.stdin is not None and not self.process.stdin.closed:
            with contextlib.suppress(BrokenPipeError):
                self.process.stdin.close()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(JOIN_SECONDS)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        return int(self.process.returncode)


def serve(handle: Callable[[str, Any, Replies, Callable[[], bool]], None]) -> None:
    """The child side: ``handle(kind, payload, replies, should_stop)`` for each request.

    Reads requests from stdin until it ends. ``should_stop`` turns true on SIGTERM or when
    the parent is gone. An exception in ``handle`` is sent back as a ``failed`` reply with its
    traceback, and ends the child.
    """
    import traceback

    replies, parent_pid = Replies(int(sys.argv[1])), int(sys.argv[2])
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    stopping = False

    def on_sigterm(signum: int, frame: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGTERM, on_sigterm)

    def should_stop() -> bool:
        return stopping or os.getppid() != parent_pid

    import torch

    torch.set_num_threads(1)  # as every worker process (small nets: overhead-bound)
    import_env_modules_from_environ(os.environ)  # the parent's env modules register here too
    requests = Requests(sys.stdin.fileno())
    try:
        while not should_stop():
            # A queued request starts at once: the replies still pending go out with its own
            # (a lane of baselines never idles until a busy parent reads the last one's).
            request = requests.next(wait=False)
            if request is None:
                replies.flush()
                request = requests.next(wait=True)
                if request is None:
                    return
            handle(request[0], request[1], replies, should_stop)
        replies.flush()
    except BrokenPipeError:
        pass  # the parent closed the reply pipe: nobody waits for the result
    except BaseException:  # reported to the parent, which raises it
        replies.send("failed", traceback.format_exc())
        with contextlib.suppress(BrokenPipeError):
            replies.flush()

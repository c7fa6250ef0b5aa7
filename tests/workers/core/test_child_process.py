"""The pipe between the core and its child processes: frames, and a child that never stalls."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from workers.core.child_process import ChildProcess, Replies, frame, read_frames


def test_frames_come_back_whole_and_in_order_however_the_bytes_are_cut() -> None:
    data = b"".join(frame("event", (i, np.arange(i))) for i in range(50))
    buffer, got = bytearray(), []
    for start in range(0, len(data), 7):  # a pipe hands out bytes in arbitrary pieces
        buffer += data[start : start + 7]
        got += list(read_frames(buffer))
    assert [payload[0] for _, payload in got] == list(range(50)) and not buffer
    np.testing.assert_array_equal(got[-1][1][1], np.arange(49))


def test_a_child_sends_more_than_the_pipe_holds_without_blocking_then_flushes() -> None:
    """A busy parent may not read for minutes: the child's work must not wait for it."""
    read_fd, write_fd = os.pipe()
    replies = Replies(write_fd)
    payload = b"x" * 4096
    for index in range(500):  # ~2 MB: about 30 times a pipe's buffer, nobody reading
        replies.send("event", (index, payload))
    assert replies.pending  # what the pipe could not take waits in memory
    received = bytearray()

    def read_all() -> None:
        while chunk := os.read(read_fd, 1 << 16):
            received.extend(chunk)

    reader = threading.Thread(target=read_all)
    reader.start()
    replies.flush()
    os.close(write_fd)
    reader.join(30)
    os.close(read_fd)
    frames = list(read_frames(received))
    assert [p[0] for _, p in frames] == list(range(500)) and not replies.pending


FLOODING_CHILD = """
from pathlib import Path
from workers.core.child_process import serve

def handle(kind, payload, replies, should_stop):
    folder, index = payload
    (Path(folder) / f"started-{index}").touch()
    for _ in range(300):  # ~1.2 MB of replies: far more than the pipe holds
        replies.send("event", b"x" * 4096)
    replies.send("done", index)

if __name__ == "__main__":
    serve(handle)
"""


def test_a_child_starts_its_next_queued_request_before_the_parent_reads_the_last_replies(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A lane of baselines: the parent may be busy for minutes when one baseline ends."""
    (tmp_path / "flooding_child.py").write_text(FLOODING_CHILD)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    child = ChildProcess("flooding_child")
    try:
        child.send("work", (str(tmp_path), 0))
        child.send("work", (str(tmp_path), 1))
        deadline = time.monotonic() + 60
        while not (tmp_path / "started-1").exists():  # nothing read yet
            assert child.process.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        done: list[int] = []
        while len(done) < 2:
            assert time.monotonic() < deadline
            done += [payload for kind, payload in child.replies() if kind == "done"]
            time.sleep(0.01)
        assert done == [0, 1]
    finally:
        child.close()

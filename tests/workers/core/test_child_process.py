"""The pipe between the core and its child processes: frames, and a child that never stalls."""

from __future__ import annotations

import os
import threading

import numpy as np

from workers.core.child_process import Replies, frame, read_frames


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

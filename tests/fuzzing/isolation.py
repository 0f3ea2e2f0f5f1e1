"""Isolation: a check run in a forked child with a memory cap and a deadline, for inputs
that may blow up (a child that dies or is killed is a Violation too)."""

from __future__ import annotations

import os
import pickle
import resource
import select
import signal
import time
from collections.abc import Callable
from pathlib import Path

from tests.fuzzing.base import Violation


def isolated(fn: Callable[[], Violation | None], target: str, limit_s: float,
             memory_bytes: int = 3 << 30) -> Violation | None:
    """fn() in a forked child whose address space may grow by `memory_bytes` at most and that
    is killed after limit_s + 5 s; a child that dies or is killed is a Violation too."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        code = 0
        try:
            os.close(read_end)
            status = Path("/proc/self/status").read_text()
            used = int(status.split("VmSize:")[1].split()[0]) * 1024
            resource.setrlimit(resource.RLIMIT_AS, (used + memory_bytes, used + memory_bytes))
            result = fn()
            with os.fdopen(write_end, "wb") as out:
                pickle.dump(result, out)
        except BaseException:  # the parent reports a silent child
            code = 70
        os._exit(code)
    os.close(write_end)
    chunks: list[bytes] = []
    deadline = time.monotonic() + limit_s + 5.0
    with os.fdopen(read_end, "rb") as pipe:
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return Violation(target, "hang", f"killed after {limit_s + 5:g} s")
            ready, _, _ = select.select([pipe], [], [], remaining)
            if ready:
                chunk = os.read(pipe.fileno(), 1 << 16)
                if not chunk:
                    break
                chunks.append(chunk)
    _, wait_status = os.waitpid(pid, 0)
    if not chunks:
        return Violation(target, "crash", f"the child ended with status {wait_status} and no answer")
    answer: Violation | None = pickle.loads(b"".join(chunks))
    return answer

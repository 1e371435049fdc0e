"""Processes of a session, read from /proc: what a signalled run leaves behind.

Each fault test starts dpct in a session of its own (``start_new_session=True``), so that the
session id, the run's own pid, finds every process it made, orphans re-parented to init
included (tests/test_faults_*.py, benchmarks/faults.py).
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from pathlib import Path


def session(sid: int) -> list[tuple[int, str]]:
    """The live processes of a session: (pid, command line)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        state, _, _, session_id = stat[stat.rindex(")") + 2 :].split()[:4]
        if int(session_id) == sid and state != "Z":
            found.append((int(entry.name), command))
    return found


def gone(sid: int, timeout: float = 15.0) -> list[tuple[int, str]]:
    """Wait for a session to empty; what is left after the timeout (killed then)."""
    deadline = time.monotonic() + timeout
    while (left := session(sid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    for pid, _ in left:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    return left


def listening(pids: list[int]) -> list[str]:
    """The listening TCP sockets that any of ``pids`` holds, as hex ``address:port``."""
    inodes = set()
    for pid in pids:
        with contextlib.suppress(OSError):
            for fd in os.listdir(f"/proc/{pid}/fd"):
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
                if link.startswith("socket:["):
                    inodes.add(link[8:-1])
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                found.append(fields[1])
    return found

"""The HTML export under faults: loopback only, nothing left behind, Ctrl-C never swallowed.

Each test runs ``dpct plan examples/paper_case1.toml --html out.html`` as a child process in
an empty directory and watches it every 10 ms: the processes it starts (read from ``/proc``,
so that one that outlives it is still known) and the TCP sockets they listen on
(``/proc/PID/fd`` socket inodes matched against ``/proc/PID/net/tcp`` and ``tcp6``). It sends
SIGINT or SIGKILL at a given moment of the export, then checks that every process seen is
gone, no socket is still listening, the exit code, and the directory.

The moments are not timed. The child runs dpct's own ``main`` behind a small wrapper that,
at each of these points, writes a marker to stderr and waits for a byte on stdin; the test
sends its signal (or not) before it sends the byte, so the signal lands exactly there:

- ``trimesh``: trimesh is about to be imported (an audit hook), by ``pinocchio.visualize``;
- ``trimesh.voxel``: trimesh imports its ``voxel`` inside ``try: ... except BaseException``,
  which swallowed a KeyboardInterrupt (issue 29);
- ``process``: a process was just started (before issue 29, the meshcat server);
- ``scene``: the scene is framed (after the imports and the meshes);
- ``commands``: the first meshcat command.

The child reuses this tree's numba cache.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import EXAMPLES, ROOT

#: The wrapper: dpct's main, with its pauses, and Python's own Ctrl-C handler (a child of a
#: shell's background job would otherwise inherit SIGINT ignored).
WRAPPER = r"""
import os, signal, subprocess, sys

signal.signal(signal.SIGINT, signal.default_int_handler)
seen = set()

def pause(name):
    if name not in seen:
        seen.add(name)
        os.write(2, f"@@{name}@@\n".encode())
        os.read(0, 1)

def audit(event, args):
    if event == "import" and args[0] in ("trimesh", "trimesh.voxel"):
        pause(args[0])

sys.addaudithook(audit)

popen_init = subprocess.Popen.__init__

def popen(self, *args, **kwargs):
    popen_init(self, *args, **kwargs)
    pause("process")

subprocess.Popen.__init__ = popen

import dpct.output.replay as replay

frame_camera = replay.frame_camera

def framed(*args, **kwargs):
    import meshcat

    set_object = meshcat.Visualizer.set_object

    def first(self, *a, **k):
        pause("commands")
        return set_object(self, *a, **k)

    meshcat.Visualizer.set_object = first
    pause("scene")
    return frame_camera(*args, **kwargs)

replay.frame_camera = framed

from dpct.cli import main

sys.exit(main(sys.argv[1:]))
"""
#: Longest a run may take [s]: a bound against a hang, not a speed check (a run takes about
#: 3 s here, and a first numba compile about 30 s).
RUN_TIMEOUT = 120
#: Longest wait for the processes of a run to be gone after it ends [s].
GONE_TIMEOUT = 5
LOOPBACK = {"127.0.0.1", "::1", "::ffff:127.0.0.1"}


# ------------------------------------------------------------------ /proc


def _parents() -> dict[int, int]:
    """Parent of every live process that is not a zombie, by pid."""
    found = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":
            found[int(entry.name)] = int(fields[1])
    return found


def _descendants(root: int, parents: dict[int, int]) -> set[int]:
    children: dict[int, list[int]] = {}
    for pid, ppid in parents.items():
        children.setdefault(ppid, []).append(pid)
    found, todo = set(), [root]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _address(hex_address: str) -> str:
    """An address of /proc/net/tcp{,6}: 32-bit words in host byte order, in hex."""
    raw = bytes.fromhex(hex_address)
    if sys.byteorder == "little":
        raw = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    return socket.inet_ntop(socket.AF_INET if len(raw) == 4 else socket.AF_INET6, raw)


def _listening(pid: int) -> dict[int, tuple[str, int]]:
    """TCP sockets that process ``pid`` listens on: (address, port) by socket inode."""
    try:
        inodes = set()
        for fd in os.scandir(f"/proc/{pid}/fd"):
            link = os.readlink(fd.path)
            if link.startswith("socket:["):
                inodes.add(int(link[8:-1]))
        if not inodes:
            return {}
        found = {}
        for table in ("tcp", "tcp6"):
            with open(f"/proc/{pid}/net/{table}") as f:
                for row in f.readlines()[1:]:
                    fields = row.split()
                    if fields[3] == "0A" and int(fields[9]) in inodes:  # LISTEN
                        address, port = fields[1].rsplit(":", 1)
                        found[int(fields[9])] = (_address(address), int(port, 16))
        return found
    except OSError:  # the process, or one of its files, is gone
        return {}


def _still_listening(inodes: set[int]) -> set[int]:
    """Which of these socket inodes still listen, in this network namespace."""
    left = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for row in f.readlines()[1:]:
                fields = row.split()
                if fields[3] == "0A" and int(fields[9]) in inodes:
                    left.add(int(fields[9]))
    return left


# ------------------------------------------------------------------ one run


class Run:
    """One ``dpct plan --html`` child, watched while it runs.

    Attributes:
        processes: every process seen in its tree, the child included: pid -> command line.
        sockets: every listening TCP socket seen: inode -> (pid, address, port).
        markers: the points the child reached, in order.
        signalled: at which marker the signal was sent, or None.
        returncode: the child's exit code (negative: the signal that ended it).
    """

    def __init__(self, tmp_path: Path):
        self.cwd = tmp_path / "run"
        self.cwd.mkdir()
        self.stderr_path = tmp_path / "stderr.txt"
        self.processes: dict[int, str] = {}
        self.sockets: dict[int, tuple[int, str, int]] = {}
        self.markers: list[str] = []
        self.signalled: str | None = None
        self.returncode: int | None = None

    def __call__(self, signum: int | None = None, at: tuple[str, ...] = ()) -> Run:
        """Run the child; send it ``signum`` at the first marker in ``at``; wait for its end."""
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        cmd = [sys.executable, "-c", WRAPPER, "plan", str(EXAMPLES / "paper_case1.toml")]
        cmd += ["--html", "out.html"]
        with open(self.stderr_path, "wb") as err:
            proc = subprocess.Popen(
                cmd,
                cwd=self.cwd,
                env=env,
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=err,
                start_new_session=True,
            )
        assert proc.stdin is not None
        self.processes[proc.pid] = "dpct"
        deadline = time.monotonic() + RUN_TIMEOUT
        try:
            while proc.poll() is None:
                if time.monotonic() > deadline:
                    pytest.fail(f"dpct did not finish within {RUN_TIMEOUT} s: {self.stderr()}")
                self._sample(proc.pid)
                for marker in self._new_markers():  # the child waits there
                    if signum is not None and self.signalled is None and marker in at:
                        os.kill(proc.pid, signum)
                        self.signalled = marker
                    with contextlib.suppress(OSError):  # the signal may have ended it
                        proc.stdin.write(b"g")
                        proc.stdin.flush()
                time.sleep(0.01)
            self.returncode = proc.returncode
            self._new_markers()
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            with contextlib.suppress(OSError):
                proc.stdin.close()
        return self

    def kill_leftovers(self) -> None:
        """Kill what the run left behind, after the checks: never leave a process running."""
        for pid in self.processes:
            if _alive(pid):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)

    def _sample(self, root: int) -> None:
        parents = _parents()
        for pid in _descendants(root, parents) | ({root} & parents.keys()):
            if pid not in self.processes:
                try:
                    with open(f"/proc/{pid}/cmdline", "rb") as f:
                        self.processes[pid] = f.read().replace(b"\0", b" ").decode()
                except OSError:
                    self.processes[pid] = "?"
            for inode, (address, port) in _listening(pid).items():
                self.sockets.setdefault(inode, (pid, address, port))

    def _new_markers(self) -> list[str]:
        lines = self.stderr().splitlines()
        new = [m[2:-2] for m in lines if m.startswith("@@") and m[2:-2] not in self.markers]
        self.markers += new
        return new

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def children(self) -> set[int]:
        return {pid for pid in self.processes if self.processes[pid] != "dpct"}

    def assert_left_nothing(self) -> None:
        """No process of the run, no socket it listened on; only loopback was listened on."""
        for _ in range(int(GONE_TIMEOUT / 0.05)):
            alive = [pid for pid in self.processes if _alive(pid)]
            if not alive:
                break
            time.sleep(0.05)
        assert not alive, f"processes left behind: {[self.processes[p] for p in alive]}"
        left = _still_listening(set(self.sockets))
        assert not left, f"sockets still listening: {[self.sockets[i] for i in left]}"
        public = [s for s in self.sockets.values() if s[1] not in LOOPBACK]
        assert not public, f"listened beyond loopback: {public}"

    def assert_interrupted(self) -> None:
        assert self.signalled, f"the run ended before the signal: {self.stderr()}"
        assert self.returncode == 130, (self.returncode, self.signalled, self.stderr())
        assert "dpct: error: interrupted (no output written)" in self.stderr()
        assert sorted(p.name for p in self.cwd.iterdir()) == [], "an output or temporary file"


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


# ------------------------------------------------------------------ the tests


@pytest.fixture
def run(tmp_path):
    """A run to make; what it leaves behind is killed once the test is done."""
    made = Run(tmp_path)
    yield made
    made.kill_leftovers()


def test_an_export_listens_on_loopback_only_and_leaves_nothing(run):
    run()
    assert run.returncode == 0, run.stderr()
    run.assert_left_nothing()
    assert sorted(p.name for p in run.cwd.iterdir()) == ["out.html"]
    assert not run.children(), run.processes  # the page is made in dpct's own process
    assert run.markers == ["trimesh", "trimesh.voxel", "scene", "commands"], run.stderr()


@pytest.mark.parametrize(
    "at",
    [("trimesh",), ("trimesh.voxel",), ("process", "commands")],
    ids=["at_trimesh", "in_trimesh", "at_server_or_commands"],
)
def test_ctrl_c_during_the_export_exits_130_and_leaves_nothing(run, at):
    run(signal.SIGINT, at)
    run.assert_interrupted()
    run.assert_left_nothing()


def test_sigkill_during_the_export_leaves_no_process_nor_socket(run):
    # At the first command: before issue 29 the meshcat server was up by then, and, having
    # written its two lines to dpct, wrote nothing more that a broken pipe would end it on.
    run(signal.SIGKILL, ("commands",))
    assert run.signalled and run.returncode == -signal.SIGKILL, (run.returncode, run.stderr())
    run.assert_left_nothing()

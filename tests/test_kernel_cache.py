"""The kernels' disk cache survives bad entries and read-only folders (docs/design.md §15).

Each run is a fresh process, since numba caches per process: it calls one small kernel of
dpct, ``closed_loop._clip``, and reports the kernels of dpct that numba compiled (its
``numba:compile`` event fires for compiles only, not for loads from the cache). Read-only
folders are read-only bind mounts in a private mount namespace: permission bits do not
stop root, but a read-only file system stops everyone. Those runs also hide numba's in-tree
cache beside the source, which the rest of the suite may have filled, behind an empty
read-only folder.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
#: The folder of the kernel's source, where numba's in-tree cache (__pycache__) lives.
SOURCE_DIR = SRC / "dpct" / "simulation"

RUN = """
import json
import numpy as np
from numba.core import event

compiles = []

class Count(event.Listener):
    def on_start(self, ev):
        function = ev.data["dispatcher"].py_func
        if function.__module__.startswith("dpct."):  # not numba's own overloads of min, max
            compiles.append(function.__name__)

    def on_end(self, ev):
        pass

event.register("numba:compile", Count())
from dpct.simulation.closed_loop import _clip

tau = np.array([[2.0, -2.0, 0.5]])
_clip(tau, np.full(3, -1.0), np.full(3, 1.0))
print(json.dumps({"tau": tau.tolist(), "compiles": compiles}))
"""
CLIPPED = [[1.0, -1.0, 0.5]]
#: A shell command that mounts folder {p} read-only on {q}, in the current mount namespace.
READ_ONLY = "mount --bind {p} {q} && mount -o remount,bind,ro {q}"


def _run(cache: Path, tmp: Path, read_only: tuple[Path, ...] = ()) -> tuple[dict, str]:
    """Run the kernel with NUMBA_CACHE_DIR=cache, the read_only folders mounted read-only."""
    env = {
        **os.environ,
        "PYTHONPATH": str(SRC),
        "NUMBA_CACHE_DIR": str(cache),
        "XDG_CACHE_HOME": str(tmp / "xdg"),  # numba's user-wide cache folder
    }
    command = [sys.executable, "-c", RUN]
    if read_only:
        in_tree, empty = SOURCE_DIR / "__pycache__", tmp / "empty"
        in_tree.mkdir(exist_ok=True)
        empty.mkdir(exist_ok=True)
        pairs = [(p, p) for p in read_only] + [(empty, in_tree)]
        mounts = " && ".join(READ_ONLY.format(p=p, q=q) for p, q in pairs)
        command = ["unshare", "-m", "sh", "-c", f'{mounts} && exec "$0" "$@"', *command]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout), done.stderr


def _can_mount_read_only(tmp: Path) -> bool:
    probe = tmp / "probe"
    probe.mkdir()
    if shutil.which("unshare") is None:
        return False
    script = f"{READ_ONLY.format(p=probe, q=probe)} && ! touch {probe}/x"
    done = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True)
    return done.returncode == 0


@pytest.fixture(scope="module")
def warm(tmp_path_factory) -> Path:
    """A cache that holds the kernel, from one cold run."""
    tmp = tmp_path_factory.mktemp("warm")
    result, _ = _run(tmp / "cache", tmp)
    assert result == {"tau": CLIPPED, "compiles": ["_clip"]}
    return tmp / "cache"


@pytest.fixture
def cache(warm, tmp_path) -> Path:
    """A copy of the warm cache, with its file times."""
    shutil.copytree(warm, tmp_path / "cache")
    (tmp_path / "xdg").mkdir()
    return tmp_path / "cache"


@pytest.fixture
def read_only_mounts(tmp_path) -> None:
    if not _can_mount_read_only(tmp_path):
        pytest.skip("needs read-only bind mounts (unshare -m, as root)")


def _entries(cache: Path, suffix: str) -> list[Path]:
    return sorted(p for p in cache.rglob(f"*{suffix}") if "_clip" in p.name)


def test_a_warm_cache_is_loaded_not_compiled(cache, tmp_path):
    assert _run(cache, tmp_path) == ({"tau": CLIPPED, "compiles": []}, "")


@pytest.mark.parametrize("suffix", [".nbc", ".nbi"])
def test_a_truncated_entry_is_a_miss_that_is_compiled_and_written_afresh(cache, tmp_path, suffix):
    """numba itself stops with EOFError: Ran out of input, on every run."""
    for entry in _entries(cache, suffix):
        entry.write_bytes(b"")
    assert _run(cache, tmp_path) == ({"tau": CLIPPED, "compiles": ["_clip"]}, "")
    assert all(entry.stat().st_size > 0 for entry in _entries(cache, suffix))
    assert _run(cache, tmp_path)[0]["compiles"] == []


def test_a_corrupt_entry_is_a_miss(cache, tmp_path):
    for entry in _entries(cache, ".nbc"):
        entry.write_bytes(b"\x80\x05not a pickle")
    assert _run(cache, tmp_path)[0] == {"tau": CLIPPED, "compiles": ["_clip"]}
    assert _run(cache, tmp_path)[0]["compiles"] == []


def test_an_entry_that_cannot_be_written_gives_one_warning_that_names_the_folder(cache, tmp_path):
    for entry in _entries(cache, ".nbi"):
        entry.unlink()
        entry.mkdir()  # numba can neither read nor replace it
    result, stderr = _run(cache, tmp_path)
    assert result == {"tau": CLIPPED, "compiles": ["_clip"]}
    (folder,) = {entry.parent for entry in _entries(cache, ".nbi")}
    assert stderr.count("dpct.kernel_cache:") == 1, stderr
    assert (
        "dpct.kernel_cache: the numba cache cannot be written (Is a directory), "
        f"so the kernels compile on every run ({folder}); make that folder writable or "
        "delete it, or set NUMBA_CACHE_DIR to a writable one" in stderr
    ), stderr


def test_a_read_only_warm_cache_is_loaded(cache, tmp_path, read_only_mounts):
    """numba skips a folder it cannot write: it compiled on every run, or found no folder."""
    before = {p: p.stat().st_mtime_ns for p in cache.rglob("*")}
    result, stderr = _run(cache, tmp_path, read_only=(cache, tmp_path / "xdg"))
    assert (result, stderr) == ({"tau": CLIPPED, "compiles": []}, "")
    assert {p: p.stat().st_mtime_ns for p in cache.rglob("*")} == before


def test_a_read_only_cache_without_the_kernel_gives_way_to_a_writable_folder(tmp_path):
    (tmp_path / "cache").mkdir()
    (tmp_path / "xdg").mkdir()
    if not _can_mount_read_only(tmp_path):
        pytest.skip("needs read-only bind mounts (unshare -m, as root)")
    result, stderr = _run(tmp_path / "cache", tmp_path, read_only=(tmp_path / "cache",))
    assert (result, stderr) == ({"tau": CLIPPED, "compiles": ["_clip"]}, "")
    assert _entries(tmp_path / "xdg", ".nbi")  # written to the user-wide folder


def test_with_no_usable_folder_the_kernels_compile_with_one_warning(tmp_path):
    """numba stops with: cannot cache function '_clip': no locator available."""
    (tmp_path / "cache").mkdir()
    (tmp_path / "xdg").mkdir()
    if not _can_mount_read_only(tmp_path):
        pytest.skip("needs read-only bind mounts (unshare -m, as root)")
    result, stderr = _run(tmp_path / "cache", tmp_path, read_only=(tmp_path,))
    assert result == {"tau": CLIPPED, "compiles": ["_clip"]}
    warning = (
        "dpct.kernel_cache: no folder can hold the numba cache, so the kernels compile on "
        f"every run ({tmp_path / 'cache'}); set NUMBA_CACHE_DIR to a writable folder"
    )
    assert stderr.count("dpct.kernel_cache:") == 1 and warning in stderr, stderr


def test_every_kernel_of_dpct_is_declared_with_the_cache():
    """A kernel declared with numba's own njit would miss the recovery above."""
    offenders = [
        f"{path.relative_to(SRC)}:{number}"
        for path in (SRC / "dpct").rglob("*.py")
        if path.name != "kernel_cache.py"
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if re.search(r"numba\.(n?jit|vectorize|guvectorize|cfunc)\b|^\s*@n?jit\b", line)
    ]
    assert not offenders, offenders

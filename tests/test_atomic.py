"""Outputs replace only regular files: links are followed, devices and FIFOs written into."""

import os
import stat
import subprocess
import sys
import threading

import pytest

from dpct.atomic import SUFFIX, target, write_all, write_text
from dpct.errors import InvalidInput


def _device(path, minor: int):
    """A private node of the memory device (1, minor) in a temporary folder, not /dev's."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
    except PermissionError:
        pytest.skip("making a device node needs CAP_MKNOD (root); CI runs as root")
    return path


def test_a_link_is_followed_and_its_target_replaced(tmp_path):
    real, link = tmp_path / "real.csv", tmp_path / "link.csv"
    real.write_text("old")
    link.symlink_to("real.csv")
    write_text(link, "new")
    assert link.is_symlink() and os.readlink(link) == "real.csv"
    assert real.read_text() == "new"


def test_a_dangling_link_makes_its_target(tmp_path):
    link = tmp_path / "link.json"
    link.symlink_to("made.json")
    write_text(link, "{}")
    assert link.is_symlink() and (tmp_path / "made.json").read_text() == "{}"


def test_a_fifo_is_written_into_not_replaced(tmp_path):
    fifo = tmp_path / "f.json"
    os.mkfifo(fifo)
    read = []
    reader = threading.Thread(target=lambda: read.append(fifo.read_text()))
    reader.start()
    write_text(fifo, "x" * 200_000)  # more than a pipe's buffer
    reader.join(timeout=30)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert read == ["x" * 200_000]


def test_a_character_device_is_written_into_and_its_failure_replaces_nothing(tmp_path):
    null, full = _device(tmp_path / "null", 3), _device(tmp_path / "full", 7)
    write_text(null, "discarded")
    assert stat.S_ISCHR(os.lstat(null).st_mode)
    kept = tmp_path / "kept.csv"
    kept.write_text("old")
    with pytest.raises(InvalidInput, match=r"cannot write full: No space left on device"):
        write_all({kept: lambda p: p.write_text("new"), full: lambda p: p.write_text("x")})
    assert stat.S_ISCHR(os.lstat(full).st_mode)
    assert kept.read_text() == "old"  # the device failed first: no regular file moved in
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full", "kept.csv", "null"]


def test_a_link_to_standard_output_writes_into_the_pipe(tmp_path):
    """/dev/stdout is /proc/self/fd/1: a pipe, or the shell's redirection, never replaced."""
    link = tmp_path / "stdout.json"
    link.symlink_to("/proc/self/fd/1")
    code = f"from dpct.atomic import write_text; write_text({str(link)!r}, 'through')"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert done.stdout == "through"
    assert link.is_symlink()


@pytest.mark.parametrize("kind", ["directory", "socket"])
def test_a_directory_or_socket_is_refused(tmp_path, kind):
    path = tmp_path / "out.json"
    if kind == "directory":
        path.mkdir()
    else:
        import socket

        server = socket.socket(socket.AF_UNIX)
        server.bind(str(path))
        server.close()
    with pytest.raises(InvalidInput, match=rf"^is a {kind}\b.* \(--json out.json\); give a"):
        target(path, "--json out.json")


def test_a_name_too_long_is_an_input_error(tmp_path):
    with pytest.raises(InvalidInput, match=r"cannot use the path: File name too long \(--json"):
        target(tmp_path / ("a" * 300), "--json " + "a" * 300)


def test_the_longest_name_writes(tmp_path):
    """A 255-byte name is allowed; its temporary file must fit too."""
    path = tmp_path / ("b" * 255)
    write_text(path, "ok")
    assert path.read_text() == "ok" and len(list(tmp_path.iterdir())) == 1


def test_a_killed_runs_temporary_file_is_removed_by_the_next_write(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], text=True,
                          capture_output=True, check=True).stdout.strip()  # fmt: skip
    stale = tmp_path / f".out.json.abc123.{dead}{SUFFIX}"
    live = tmp_path / f".out.json.def456.{os.getpid()}{SUFFIX}"  # a run still writing
    other = tmp_path / f".other.json.abc123.{dead}{SUFFIX}"
    for path in (stale, live, other):
        path.write_text("partial")
    write_text(tmp_path / "out.json", "{}")
    assert not stale.exists() and live.exists() and other.exists()

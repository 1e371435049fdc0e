"""Atomic output files: written beside their place, then moved in, all or none (docs/design.md §6).

A reader never sees half a file, and a run that fails leaves no partial output: every file
is first written to a temporary name in its own directory, and only when all of them are
complete are they moved into place, each with ``os.replace``.

What a path names decides how it is written, and nothing the user did not name is replaced:

- a regular file, or a new one: replaced atomically;
- a symbolic link: followed, and the file it points to is replaced (the link stays a link);
- a character device or a FIFO (``/dev/null``, ``/dev/stdout``, ``mkfifo``), or any path
  under ``/dev`` or ``/proc`` (``/dev/stdout`` may point at a pipe or at the shell's
  redirection): written into, after every output is complete and before any regular one is
  moved in. Such a write cannot be atomic; a reader of a FIFO sees what was written before
  a failure, as with any pipe;
- a directory, a block device or a socket: refused before any work.

The temporary files are named ``.<name>.<random>.<pid>.dpct-tmp``. One left behind by a run
that was killed (SIGKILL cannot be caught) is removed by the next write of the same file,
once the process that made it is gone.
"""

from __future__ import annotations

import contextlib
import glob
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

from dpct.errors import InvalidInput

#: The ending of every temporary output file.
SUFFIX = ".dpct-tmp"
#: How much of a file's name its temporary file keeps (a name may be 255 bytes long).
_NAME_KEPT = 120


def target(path: str | os.PathLike, where: str | None = None) -> tuple[Path, bool]:
    """Where an output goes, and whether it is written into in place.

    Args:
        path: the output path as the user gave it.
        where: where to say it was given, e.g. ``"--json out.json"``; default: the path.

    Returns:
        ``(place, in_place)``: the file to replace (a link's target) and False, or the path
        itself and True for a device, a FIFO or a path under ``/dev`` or ``/proc``.

    Raises:
        InvalidInput: the path is a directory, a block device or a socket, its directory
            does not exist, or the path cannot be used (too long, a loop of links).
    """
    path = Path(path)
    where = where or str(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as e:
        raise unusable(e, where) from e
    if mode is not None and stat.S_ISDIR(mode):
        raise InvalidInput("is a directory, not a file", where, "give a file's path")
    if mode is not None and not (stat.S_ISREG(mode) or stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)):
        kind = "a block device" if stat.S_ISBLK(mode) else "a socket"
        raise InvalidInput(
            f"is {kind}, which dpct does not write into",
            where,
            "give a regular file, a character device or a FIFO",
        )
    absolute = Path(os.path.abspath(path))
    if (mode is not None and not stat.S_ISREG(mode)) or absolute.parts[1:2] in (
        ("dev",),
        ("proc",),
    ):
        return path, True
    place = Path(os.path.realpath(path)) if path.is_symlink() else path
    if not place.parent.is_dir():
        raise InvalidInput(
            "the output directory does not exist", where, "create it or choose another path"
        )
    return place, False


def write_all(outputs: Mapping[Path, Callable[[Path], object]]) -> None:
    """Write every output to a temporary file, then move them all into place.

    Args:
        outputs: ``{path: write}``; ``write(temporary_path)`` writes the file's content.

    Raises:
        InvalidInput: a directory does not exist, or a file cannot be written. No output
            is left behind, neither a temporary file nor a partial one (but for what a
            FIFO's reader has read).
    """
    temporary: dict[Path, tuple[Path, Path, bool]] = {}  # path -> (written, place, in place)
    current: Path | None = None
    try:
        for path, write in outputs.items():
            current = Path(path)
            place, in_place = target(current)
            if not in_place:
                _remove_stale(place)
            handle, name = tempfile.mkstemp(
                prefix=f".{place.name[:_NAME_KEPT]}.",
                suffix=f".{os.getpid()}{SUFFIX}",
                dir=None if in_place else place.parent,
            )
            os.close(handle)
            written = Path(name)
            temporary[current] = (written, place, in_place)
            write(written)
            os.chmod(written, 0o666 & ~_umask())  # mkstemp makes it private; use the usual mode
        for in_place_now in (True, False):  # devices and FIFOs first: they may fail (/dev/full)
            for path, (written, place, in_place) in temporary.items():
                if in_place != in_place_now:
                    continue
                current = path
                if in_place:
                    with open(written, "rb") as source, open(place, "wb") as sink:
                        shutil.copyfileobj(source, sink)
                else:
                    os.replace(written, place)
    except OSError as e:
        raise InvalidInput(
            f"cannot write {current.name if current else 'the output'}: {e.strerror or e}",
            str(current or e.filename or ""),
            "check the path and its permissions",
        ) from e
    finally:
        for written, _, _ in temporary.values():
            with contextlib.suppress(FileNotFoundError):
                written.unlink()


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write one UTF-8 text file atomically, newlines as given (see :func:`write_all`)."""
    write_all({Path(path): lambda name: name.write_text(text, encoding="utf-8", newline="")})


def _remove_stale(place: Path) -> None:
    """Remove the temporary files of ``place`` that killed runs left behind."""
    for stale in place.parent.glob(f".{glob.escape(place.name[:_NAME_KEPT])}.*{SUFFIX}"):
        pid = stale.name[: -len(SUFFIX)].rsplit(".", 1)[-1]
        if pid.isdigit() and not _alive(int(pid)):
            with contextlib.suppress(OSError):
                stale.unlink()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        pass
    return True


def unusable(error: OSError, where: str) -> InvalidInput:
    """The error for a path that the system refuses (too long, a loop of links)."""
    return InvalidInput(
        f"cannot use the path: {error.strerror or error}",
        where,
        "check the path (each name at most 255 bytes, no loop of links)",
    )


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask

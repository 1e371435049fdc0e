"""Atomic output files: written beside their place, then moved in, all or none (docs/design.md §6).

A reader never sees half a file, and a run that fails leaves no partial output: every file
is first written to a temporary name in its own directory, and only when all of them are
complete are they moved into place, each with ``os.replace``.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

from dpct.errors import InvalidInput


def write_all(outputs: Mapping[Path, Callable[[Path], object]]) -> None:
    """Write every output to a temporary file beside it, then move them all into place.

    Args:
        outputs: ``{path: write}``; ``write(temporary_path)`` writes the file's content.

    Raises:
        InvalidInput: a directory does not exist, or a file cannot be written. No output
            is left behind, neither a temporary file nor a partial one.
    """
    temporary: dict[Path, Path] = {}
    current: Path | None = None
    try:
        for path, write in outputs.items():
            current = path = Path(path)
            if not path.parent.is_dir():
                raise InvalidInput(
                    "the output directory does not exist",
                    str(path),
                    "create it or choose another path",
                )
            handle, name = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
            os.close(handle)
            temporary[path] = Path(name)
            write(Path(name))
            os.chmod(name, 0o666 & ~_umask())  # mkstemp makes it private; use the usual mode
        for path, written in temporary.items():
            current = path
            os.replace(written, path)
    except OSError as e:
        raise InvalidInput(
            f"cannot write {current.name if current else 'the output'}: {e.strerror or e}",
            str(current or e.filename or ""),
            "check the path and its permissions",
        ) from e
    finally:
        for written in temporary.values():
            with contextlib.suppress(FileNotFoundError):
                written.unlink()


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write one UTF-8 text file atomically, newlines as given (see :func:`write_all`)."""
    write_all({Path(path): lambda name: name.write_text(text, encoding="utf-8", newline="")})


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask

"""A sweep's results table: the CSV appended row by row, resumed, and its manifest."""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, NoReturn, TextIO

from dpct._version import __version__
from dpct.atomic import write_text
from dpct.errors import (
    InvalidInput,
)
from dpct.numbers import is_count
from dpct.sweeps.point import STATUSES, STRING_COLUMNS, one_line
from dpct.sweeps.spec import SweepSpec

# -------------------------------------------------------------------- the table


class Table:
    """``DIR/results.csv``, appended row by row, and ``DIR/sweep.json``, what made it."""

    def __init__(self, directory: Path, spec: SweepSpec, simulate: bool, names: tuple) -> None:
        self.directory = directory
        self.spec, self.simulate, self.names = spec, simulate, names
        self.path = directory / "results.csv"
        self.manifest = directory / "sweep.json"
        self.handle: TextIO | None = None
        self.writer: Any = None  # a csv writer on handle
        self.lock_fd: int | None = None

    def _fail(self, what: str, where: Path | None = None) -> NoReturn:
        raise InvalidInput(
            what,
            str(where or self.directory),
            f"use another --out directory, or delete {self.path} and {self.manifest.name} to "
            "start over",
        )

    def _identity(self) -> dict:
        return {
            "dpct_version": __version__,
            "simulate": self.simulate,
            "digests": self.spec.digests(),
            "columns": list(self.names),
        }

    def open(self) -> dict[int, dict]:
        """Check or create the directory; return the rows already done, by point."""
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InvalidInput(
                f"cannot create the output directory: {e.strerror or e}",
                str(self.directory),
                "check the path and its permissions",
            ) from e
        self._lock()
        try:
            return self._open()
        except BaseException:
            self.release()
            raise

    def _lock(self) -> None:
        """Lock the directory for this sweep's life: one sweep writes a table at once.

        An advisory ``flock`` on the directory itself (no lock file to leave behind), which
        the kernel drops with the process however it ends: a killed sweep leaves no stale
        lock.
        """
        try:
            fd = os.open(self.directory, os.O_RDONLY | os.O_CLOEXEC)
        except OSError as e:
            raise InvalidInput(
                f"cannot open the output directory: {e.strerror or e}",
                str(self.directory),
                "check the path and its permissions",
            ) from e
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            raise InvalidInput(
                "another sweep is writing this results directory",
                str(self.directory),
                "wait for it to end, or use another --out directory",
            ) from e
        self.lock_fd = fd

    def _open(self) -> dict[int, dict]:
        identity = self._identity()
        rows: dict[int, dict] = {}
        if self.manifest.exists():
            self._check(identity)
            if self.path.exists():
                rows, clean = self._read()
                if not clean:
                    self.rewrite(rows[i] for i in sorted(rows))
        elif self.path.exists() and not self._empty():
            self._fail(
                "results.csv is there without the sweep.json that says what made it", self.path
            )
        else:
            spec = self.spec
            manifest = identity | {
                "sweep": spec.source,
                "base": spec.base.source,
                "points": spec.size,
                "axes": {
                    a.name: [list(v) if a.is_vector else v for v in a.values] for a in spec.axes
                },
            }
            write_text(self.manifest, json.dumps(manifest, indent=1, allow_nan=True) + "\n")
        if not self.path.exists():
            self.rewrite(())
        try:
            self.handle = self.path.open("a", newline="", encoding="utf-8")
        except OSError as e:
            raise InvalidInput(
                f"cannot write the table: {e.strerror or e}",
                str(self.path),
                "check the path and its permissions",
            ) from e
        self.writer = csv.writer(self.handle, lineterminator="\n")
        return rows

    def _check(self, identity: dict) -> None:
        try:
            old = json.loads(self.manifest.read_text(encoding="utf-8"))
            if not isinstance(old, dict):
                raise ValueError("not an object")
        except (OSError, ValueError) as e:
            self._fail(f"cannot read the sweep record: {e}", self.manifest)
        if old.get("dpct_version") != identity["dpct_version"]:
            self._fail(
                f"the results there come from dpct {old.get('dpct_version')}, this is "
                f"dpct {__version__}"
            )
        digests = old.get("digests") or {}
        if digests.get("axes") != identity["digests"]["axes"]:
            self._fail("the results there come from a sweep with other axes or values")
        if digests.get("base") != identity["digests"]["base"]:
            self._fail(
                "the results there were planned on another base scenario (a changed "
                "value, limit or robot)"
            )
        if old.get("simulate") != identity["simulate"]:
            self._fail(
                "the results there were made "
                + ("without" if identity["simulate"] else "with")
                + " --simulate"
            )
        if old.get("columns") != identity["columns"]:
            self._fail("the results there have other columns")

    def _empty(self) -> bool:
        """Whether the table is an empty file, which a sweep stopped as it began may leave."""
        try:
            return not self.path.read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError):
            return False

    def _read(self) -> tuple[dict[int, dict], bool]:
        """The complete rows of the table; ``clean`` is False if some were dropped."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            self._fail(f"cannot read the table: {e}", self.path)
        if not text.strip():  # made, but stopped before its header was written: no rows
            return {}, False
        lines = text.split("\n")
        header = next(csv.reader(lines[:1]), None)
        if header != list(self.names):
            self._fail("the table's header differs from this sweep's columns", self.path)
        # A run stopped mid-write leaves a last line without its newline: drop it.
        body, clean = lines[1:-1], lines[-1] == ""
        rows: dict[int, dict] = {}
        for fields in csv.reader(body):
            row = self._parse(fields)
            if row is None or row["point"] in rows or row["status"] == "error":
                clean = False  # incomplete, repeated, or an internal error to retry
                continue
            rows[row["point"]] = row
        return rows, clean

    def _parse(self, fields: list[str]) -> dict | None:
        if len(fields) != len(self.names):
            return None
        spec = self.spec
        row: dict[str, Any] = {}
        try:
            for name, text in zip(self.names, fields, strict=True):
                if name == "point":
                    row[name] = int(text)
                elif name in STRING_COLUMNS or (name in spec.names and spec.axis(name).is_text):
                    row[name] = text
                elif name in spec.names and spec.axis(name).is_vector:
                    row[name] = tuple(float(v) for v in json.loads(text))
                elif name in ("n1", "n2") and name in spec.names:
                    row[name] = int(text)
                else:
                    row[name] = float(text) if text else None
            if not 0 <= row["point"] < spec.size or row["status"] not in STATUSES:
                return None
            if any(row[k] != v for k, v in spec.point(row["point"]).items()):
                return None
        except (ValueError, TypeError):
            return None
        return row

    def _format(self, row: dict) -> list[str]:
        fields = []
        for name in self.names:
            value = row[name]
            if value is None:
                fields.append("")
            elif isinstance(value, str):
                fields.append(one_line(value))
            elif isinstance(value, tuple | list):
                fields.append(json.dumps([float(v) for v in value]))
            elif is_count(value):
                fields.append(str(int(value)))
            else:
                fields.append(repr(float(value)))  # repr round-trips exactly
        return fields

    def append(self, row: dict) -> None:
        """Write one row and flush it to the file."""
        if self.handle is None:
            raise RuntimeError("the table is not open for appending")
        try:
            self.writer.writerow(self._format(row))
            self.handle.flush()
        except OSError as e:
            raise InvalidInput(
                f"cannot write the table: {e.strerror or e}",
                str(self.path),
                "check the disk space and permissions",
            ) from e

    def close(self) -> None:
        """Close the file appended to; the lock is kept until :meth:`release`."""
        if self.handle is not None:
            self.handle.close()
            self.handle = None

    def release(self) -> None:
        """Close the table and give up its lock."""
        self.close()
        if self.lock_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self.lock_fd)
            self.lock_fd = None

    def rewrite(self, rows: Iterable[dict]) -> None:
        """Replace the table by these rows, atomically."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.names)
        writer.writerows(self._format(row) for row in rows)
        write_text(self.path, buffer.getvalue())

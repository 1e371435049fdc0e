"""Files shipped with dpct: the paper's arm and the example scenarios."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def shipped(kind: str, name: str) -> Path:
    """Path of a shipped file, e.g. ``shipped("examples", "paper_case1.toml")``.

    Wheels carry ``robots/`` and ``examples/`` inside the package; a source checkout has them
    at the repository's top level.

    Args:
        kind: ``"robots"`` or ``"examples"``.
        name: the file's name.
    """
    for root in (_PACKAGE, _PACKAGE.parents[1]):
        path = root / kind / name
        if path.is_file():
            return path
    raise FileNotFoundError(f"dpct does not ship {kind}/{name}")

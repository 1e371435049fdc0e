"""The package's layers (docs/design.md §3): no module imports from a layer above its own."""

from __future__ import annotations

import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "dpct"
#: The layers, lowest first; the base modules at the root are layer 0.
LAYERS = ("", "model", "planning", "simulation", "sweeps", "output")
#: The root modules on top of every layer.
TOP = {"cli.py", "__init__.py"}


def _layer(module: str) -> int:
    first = module.split(".")[1] if module.count(".") else ""
    return LAYERS.index(first) if first in LAYERS else 0


def test_no_import_runs_upward():
    upward = []
    for path in PACKAGE.rglob("*.py"):
        relative = path.relative_to(PACKAGE)
        if len(relative.parts) == 1 and relative.name in TOP:
            continue
        own = LAYERS.index(relative.parts[0]) if len(relative.parts) > 1 else 0
        for target in re.findall(r"^\s*(?:from|import) (dpct(?:\.\w+)+)", path.read_text(), re.M):
            if _layer(target) > own:
                upward.append(f"{relative} imports {target}")
    assert not upward, upward
    assert {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"} >= set(
        LAYERS[1:]
    )


def test_every_public_name_loads_and_the_static_imports_match_the_lazy_map():
    """The flat API is loaded on first use; the TYPE_CHECKING imports for tools list the same
    names as the lazy map, and every name of __all__ resolves."""
    import dpct

    for name in dpct.__all__:
        assert getattr(dpct, name) is not None, name
    source = (PACKAGE / "__init__.py").read_text()
    block = source[source.index("if TYPE_CHECKING:") : source.index("def __getattr__")]
    static = {
        name.strip()
        for names in re.findall(r"^\s+from dpct\.[\w.]+ import (.+)$", block, re.M)
        for name in names.split(",")
    }
    assert static == set(dpct._LAZY)

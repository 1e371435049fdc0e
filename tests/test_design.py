"""docs/design.md is the design the code cites: every cited section exists there."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_cited_section_of_the_design_exists():
    headings = set()
    for line in (ROOT / "docs" / "design.md").read_text().splitlines():
        match = re.match(r"#{2,3} (\d+(?:\.\d+)?)[. ]", line)
        if match:
            headings.add(match.group(1))
    cited = {}
    for path in [*(ROOT / "src" / "dpct").rglob("*.py"), *(ROOT / "tests").glob("*.py")]:
        for section in re.findall(r"docs/design\.md §(\d+(?:\.\d+)?)", path.read_text()):
            cited.setdefault(section.rstrip("."), path.name)
    assert len(cited) >= 10
    missing = {s: f for s, f in cited.items() if s not in headings}
    assert not missing, f"cited but not in docs/design.md: {missing}"
    assert not any("DESIGN §" in p.read_text() for p in (ROOT / "src" / "dpct").rglob("*.py"))

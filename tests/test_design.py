"""docs/design.md is the design the code cites: every cited section exists there."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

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


def _anchors(path: Path) -> set[str]:
    """GitHub's anchors of a Markdown file's headings (outside code blocks)."""
    anchors, fenced = set(), False
    for line in path.read_text().splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (match := re.match(r"#{1,6} (.+)", line)):
            slug = re.sub(r"[^\w\- ]", "", match.group(1).strip().lower())
            anchors.add(slug.replace(" ", "-"))
    return anchors


def test_every_relative_link_of_the_readme_and_docs_resolves():
    pages = [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    links = 0
    for page in pages:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if re.match(r"[a-z]+:", target):
                continue  # http(s), mailto: not checked here
            path, _, anchor = target.partition("#")
            file = (page.parent / path).resolve() if path else page
            assert file.is_file(), f"{page.name} links to {target}, which does not exist"
            if anchor:
                assert anchor in _anchors(file), f"{page.name} links to {target}: no such heading"
            links += 1
    assert links >= 20  # the README's links into docs/design.md, at least


def test_the_readmes_python_examples_run_and_print_what_it_says(tmp_path, monkeypatch):
    """Every Python block of the README runs, in order, as a user would paste them (paths
    relative to the checkout; outputs into a temporary folder), and the first prints the
    block that the README shows after it."""
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    printed = re.search(r"```python\n.*?```\n\nprints\n\n```\n(.*?)```", text, re.S).group(1)
    assert len(blocks) >= 4
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__main__"}  # as a script the user runs
    output = io.StringIO()
    with contextlib.redirect_stdout(output):
        for block in blocks:
            for folder in ("examples", "robots"):
                block = block.replace(f'"{folder}/', f'"{ROOT / folder}/')
            exec(compile(block, "README.md", "exec"), namespace)
    assert output.getvalue().startswith(printed)
    assert namespace["halted"].trajectory.qd[-1] == pytest.approx(0.0, abs=1e-9)
    assert namespace["result"].counts()["ok"] > 0

"""The README and docs/ pages: every relative link resolves, every quoted code path exists.

Links: ``[text](target)`` and ``![alt](target)`` outside code, relative to the page; a
``#anchor`` into a markdown page must name one of its headings (GitHub's slugs). Code paths:
``app/...``, ``sim/...``, ``tests/...`` (globs allowed, ``::test`` ids cut off) and dotted
``app.x.y`` / ``sim.x.y`` names (the last part may be an attribute of the module before it),
so a moved module shows up here instead of in a reader's shell.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
CODE_SPAN = re.compile(r"`[^`\n]*`")
FENCE = re.compile(r"^\s*(```|~~~)")
PATH = re.compile(r"(?<![\w/.\-])(?:app|sim|tests)(?:/[\w.*\-]+)+/?")
DOTTED = re.compile(r"(?<![\w/.\-])(?:app|sim)(?:\.\w+)+")
NOT_PATHS = {"sim/PSM1"}  # a ROS namespace in docs/dvrk.md


def _ids(pages: list[Path]) -> list[str]:
    return [str(p.relative_to(ROOT)) for p in pages]


def _prose_lines(text: str) -> list[str]:
    """The page's lines outside fenced code blocks."""
    out, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
        elif not fenced:
            out.append(line)
    return out


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    for line in _prose_lines(page.read_text(encoding="utf-8")):
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m:
            slug = _slug(m.group(1))
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            if n:
                seen[f"{slug}-{n}"] = 1
    return set(seen)


def _links(page: Path) -> list[str]:
    lines = _prose_lines(page.read_text(encoding="utf-8"))
    return [t for line in lines for t in LINK.findall(CODE_SPAN.sub("", line))]


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_every_relative_link_points_to_an_existing_file_and_heading(page: Path) -> None:
    broken = []
    for target in _links(page):
        if re.match(r"[a-z][a-z0-9+.\-]*:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{target}: no heading #{anchor} in {dest.name}")
    assert not broken, f"{page.name}: " + "; ".join(broken)


def _module_file(parts: list[str]) -> Path | None:
    base = ROOT.joinpath(*parts)
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _dotted_exists(name: str) -> bool:
    parts = name.split(".")
    if _module_file(parts):
        return True
    module = _module_file(parts[:-1])  # the last part: a name defined or imported there
    name = re.escape(parts[-1])
    defined = rf"^\s*(?:def|class)\s+{name}\b|^{name}\s*[:=]|^\s*(?:from|import)\s.*\b{name}\b"
    return module is not None and re.search(defined, module.read_text(), re.MULTILINE) is not None


def _path_exists(path: str) -> bool:
    path = path.rstrip("/.")
    if "*" in path:
        return any(ROOT.glob(path))
    return (ROOT / path).exists()


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_every_quoted_code_path_exists(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    text = LINK.sub("", text)  # link targets are the other test's
    missing = sorted(
        {p for p in PATH.findall(text) if p not in NOT_PATHS and not _path_exists(p)}
        | {
            d
            for d in DOTTED.findall(text)
            if not d.endswith((".py", ".md", ".toml")) and not _dotted_exists(d)
        }
    )
    assert not missing, f"{page.name} quotes paths that do not exist: {', '.join(missing)}"


def test_the_readme_stays_short_with_the_two_commands_first() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    first_block = text.split("```")[1]
    assert "make console" in first_block and "make test" in first_block

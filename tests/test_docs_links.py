"""The README and docs/ hold together: every relative link in README.md and docs/**/*.md names a file that
exists, and every anchor (`page.md#section`, `#section`) names a heading of that page (GitHub's slugs). The
README's test command is the one .ci/run runs."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^\s*(```|~~~)")
CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1")


def prose_lines(text: str) -> list[tuple[int, str]]:
    """The lines outside fenced code blocks, numbered from 1, with inline code spans blanked."""
    out, fenced = [], False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((number, CODE_SPAN.sub("", line)))
    return out


def links(text: str) -> list[tuple[int, str]]:
    """(line, target) of every Markdown link and image outside code."""
    return [(n, m.group(1)) for n, line in prose_lines(text) for m in LINK.finditer(line)]


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, markup and punctuation dropped, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)   # a link in a heading keeps its text
    text = text.strip().lower().replace("`", "")
    text = re.sub(r"[^\w\- ]", "", text)   # \w keeps letters of every script, digits and _
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading's anchor on a page, with GitHub's -1, -2, ... for repeated headings."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(text):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        base = slug(m.group(1))
        count = seen.get(base, 0)
        seen[base] = count + 1
        out.add(base if count == 0 else f"{base}-{count}")
    return out


def broken_links(page: Path, text: str) -> list[str]:
    """Each broken relative link of one page, as 'page:line: target: what is wrong'."""
    problems = []
    for line, target in links(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):   # http:, https:, mailto: ...
            continue
        path_part, _, anchor = target.partition("#")
        dest = (page.parent / path_part).resolve() if path_part else page
        where = f"{page.relative_to(ROOT) if page.is_relative_to(ROOT) else page}:{line}: {target}"
        if path_part and not dest.exists():
            problems.append(f"{where}: no file {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest}")
            continue
        if anchor and dest.suffix == ".md":
            headings = anchors(text if not path_part else dest.read_text(encoding="utf-8"))
            if anchor not in headings:
                problems.append(f"{where}: no heading with the anchor #{anchor} in {dest.name}")
    return problems


def test_slugs_are_githubs():
    assert slug("Quick start") == "quick-start"
    assert slug("What a playing tab sends (issue 11)") == "what-a-playing-tab-sends-issue-11"
    assert slug("The hold, R = 10 case: `hold` & `exchange`") == "the-hold-r--10-case-hold--exchange"
    assert slug("In short, the presets' figures and the page") == "in-short-the-presets-figures-and-the-page"
    assert anchors("# A\n## A\n```\n# not a heading\n```\n## A\n") == {"a", "a-1", "a-2"}


def test_checker_finds_a_missing_file_and_a_missing_anchor(tmp_path):
    (tmp_path / "other.md").write_text("# Present\n", encoding="utf-8")
    page = tmp_path / "page.md"
    text = ("# Here\n[ok](other.md#present) [self](#here) [web](https://example.org/x.md) [no](#there)\n"
            "[gone](missing.md) and [bad anchor](other.md#absent) ![img](pic.png)\n"
            "`[in code](nowhere.md)`\n```\n[in a fence](nowhere.md)\n```\n")
    problems = broken_links(page, text)
    assert len(problems) == 4, problems
    assert any("#there" in p and ":2:" in p for p in problems)
    assert any("missing.md" in p and ":3:" in p for p in problems)
    assert any("#absent" in p for p in problems)
    assert any("pic.png" in p for p in problems)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_anchor_resolves(page):
    problems = broken_links(page, page.read_text(encoding="utf-8"))
    assert not problems, "broken links:\n" + "\n".join(problems)


def test_the_readme_links_every_page_of_the_manual():
    linked = {(ROOT / t.partition("#")[0]).resolve() for _, t in links((ROOT / "README.md").read_text("utf-8"))}
    missing = [p.name for p in sorted((ROOT / "docs").glob("*.md")) if p.resolve() not in linked]
    assert not missing, f"docs pages the README does not link: {missing}"


def test_readme_quotes_the_test_command_ci_runs():
    """The quick start's test command is .ci/run, and the README spells out the pytest lines .ci/run runs."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "\nbash .ci/run " in readme
    runs = [re.sub(r"\s*>.*$", "", line.split("||")[0]).strip().replace('"${CI_WORKERS:-auto}"', "auto")
            for line in ci.splitlines() if line.startswith(".venv/bin/python -m pytest")]
    assert len(runs) == 2, runs
    flat = " ".join(readme.split())
    for run in runs:
        assert f"`{run}`" in flat, f"the README does not show .ci/run's command: {run}"


def test_readme_is_the_front_door():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 250

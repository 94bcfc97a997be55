"""The repository's documents stand on their own: nothing cites the reference material outside
the repository, and every ``protocol.md §N`` / ``paper.md §N`` citation names a section that
exists in ``docs/``."""

from __future__ import annotations

import functools
import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".sh", ".cfg", ".txt"}
SKIP_DIRS = {".git", ".venv", "build", "dist", "__pycache__", ".pytest_cache", ".hypothesis"}

# The outside reference documents, under any of the spellings used before docs/ had them.
OUTSIDE_DOCS = re.compile(r"\.\./shared/docs|/work/shared|shared/docs/|p2os-protocol\.md")
OUTSIDE_DATA = re.compile(r"\.\./shared")
CITATION = re.compile(r"(protocol|paper)\.md[`\])]*((?:(?:\s|,|and|/)*§\s*\d+(?:\.\d+)?)+)")
SECTION = re.compile(r"§\s*(\d+(?:\.\d+)?)")
HEADING = re.compile(r"^#{2,4} (\d+(?:\.\d+)?)[.\s]", re.M)


@functools.lru_cache(maxsize=1)
def _texts() -> tuple[tuple[Path, str], ...]:
    out = []
    for top, dirs, names in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIP_DIRS and not d.startswith(".") and not d.endswith(".egg-info")]
        for name in names:
            if Path(name).suffix in SUFFIXES:
                p = Path(top, name)
                out.append((p.relative_to(ROOT), p.read_text(encoding="utf-8", errors="replace")))
    return tuple(out)


def _files():
    return iter(_texts())


def test_nothing_cites_documents_outside_the_repository():
    bad = [f"{rel}:{n}" for rel, text in _files() if rel != Path("tests/test_docs.py")
           for n, line in enumerate(text.splitlines(), 1) if OUTSIDE_DOCS.search(line)]
    assert not bad, f"cites ../shared/docs (write it into docs/ instead): {bad}"


def test_only_the_readme_data_note_and_tests_name_the_shared_data():
    bad = []
    for rel, text in _files():
        if rel.parts[0] in ("tests", "benchmarks"):
            continue  # tests and benchmarks read the real frames when they are present
        for n, line in enumerate(text.splitlines(), 1):
            if OUTSIDE_DATA.search(line) and not (rel == Path("README.md") and "real depth frames" in line):
                bad.append(f"{rel}:{n}")
    assert not bad, bad


def test_every_section_citation_exists():
    sections = {name: set(HEADING.findall((ROOT / "docs" / f"{name}.md").read_text(encoding="utf-8")))
                for name in ("protocol", "paper")}
    assert {"1", "1.1", "4.3", "10"} <= sections["protocol"] and {"3.5", "5.1", "7.6"} <= sections["paper"]
    missing, seen = [], 0
    for rel, text in _files():
        for m in CITATION.finditer(text):
            for sec in SECTION.findall(m.group(2)):
                seen += 1
                if sec not in sections[m.group(1)]:
                    missing.append(f"{rel}: {m.group(1)}.md §{sec}")
    assert seen > 50, seen  # the citations are really being found
    assert not missing, missing

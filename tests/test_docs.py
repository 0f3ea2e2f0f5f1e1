"""The contract the code refers to is in the repository: every contract page, `docs/...` path
and named section that the code, the tests, the firmware, README.md or docs/ mention exists,
and every relative Markdown link in README.md and docs/ resolves to a file."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: where references are looked for (folders searched recursively)
SCANNED = ("estimator", "server", "web", "bench", "tests", "firmware", "docs", "README.md")
TEXT_SUFFIXES = {".py", ".pyx", ".pxd", ".pyi", ".js", ".mjs", ".html", ".css", ".md", ".c",
                 ".h", ".ino", ".txt", ".toml", ".yml", ".yaml", ".cfg", ".ini", ".sh"}
TEXT_NAMES = {"Makefile", "Dockerfile"}
SKIPPED_DIRS = {"__pycache__", ".git", "node_modules", "build", ".venv", ".pytest_cache",
                ".mypy_cache", ".ruff_cache"}
MAX_BYTES = 1_000_000  # no source or page is this large; data files are not references

#: a contract page named by its file name, wherever it is said to live
PAGE = re.compile(r"(?<![\w.-])((?:api|conventions|formats|identifiability|thesis-notes"
                  r"|architecture)\.md)(?![\w-])")
#: a path into docs/ (from the repository root, or ../docs/ from a subfolder)
DOCS_PATH = re.compile(r"(?<![\w./-])((?:\.\./)*docs/[\w./*-]*[\w*])")
#: a named section: `docs/api.md "Live stream messages"`, `docs/protocol.md, "Control", "Sensor info"`
SECTION = re.compile(r"(?<![\w.-])(?:docs/)?([\w-]+)\.md\)?(?:'s)?,?[ \t]+\(?"
                     r"((?:\"[^\"\n]+\"(?:,[ \t]*)?)+)")
#: a numbered section: `conventions §3`, `docs/formats.md §7`
NUMBERED = re.compile(r"(?<![\w.-])([\w-]+)(?:\.md)?,? §[ \t]?(\d+)")
#: Markdown inline links and images `[text](target "title")`, and reference definitions
LINK = re.compile(r"!?\[[^\]\n]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE = re.compile(r"^\s{0,3}\[[^\]\n]+\]:\s*<?(\S+?)>?(?:\s|$)", re.M)
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
INLINE_CODE = re.compile(r"`[^`\n]+`")


def scanned_files() -> Iterator[Path]:
    for name in SCANNED:
        top = ROOT / name
        paths = [top] if top.is_file() else top.rglob("*")
        for path in paths:
            if SKIPPED_DIRS.intersection(path.relative_to(ROOT).parts) or not path.is_file():
                continue
            text = path.suffix in TEXT_SUFFIXES or path.name in TEXT_NAMES
            if text and path.stat().st_size <= MAX_BYTES:
                yield path


def texts() -> Iterator[tuple[Path, str]]:
    for path in scanned_files():
        try:
            yield path, path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue


def where(path: Path, text: str, index: int) -> str:
    return f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, index) + 1}"


def headings(page: Path) -> list[str]:
    """The page's heading texts (outside code blocks), lower case."""
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    return [line.lstrip("#").strip().lower() for line in text.splitlines()
            if re.match(r"#{1,6}\s", line)]


def markdown_pages() -> list[Path]:
    return [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]


def test_named_pages_and_paths_exist() -> None:
    missing: list[str] = []
    found = 0
    for path, text in texts():
        for m in PAGE.finditer(text):
            found += 1
            if text.endswith("docs/", 0, m.start()):
                continue  # a docs/ path: checked as one below
            if not (DOCS / m.group(1)).is_file():
                missing.append(f"{where(path, text, m.start())}: {m.group(1)} (no docs/{m.group(1)})")
        for m in DOCS_PATH.finditer(text):
            found += 1
            named = re.sub(r"^(\.\./)+", "", m.group(1))
            if not (any(ROOT.glob(named)) if "*" in named else (ROOT / named).exists()):
                missing.append(f"{where(path, text, m.start())}: {m.group(1)} (no such file)")
    assert found > 20, "the scan found hardly any reference: is the pattern broken?"
    assert not missing, "named but not in the repository:\n" + "\n".join(missing)


def test_named_sections_exist() -> None:
    missing: list[str] = []
    for path, text in texts():
        for m in SECTION.finditer(text):
            page = DOCS / f"{m.group(1)}.md"
            if not page.is_file():
                continue  # not a page of docs/ (README, firmware/README.md): not checked here
            titles = headings(page)
            for name in re.findall(r"\"([^\"]+)\"", m.group(2)):
                if not any(name.lower() in title for title in titles):
                    missing.append(f"{where(path, text, m.start())}: no section \"{name}\" in "
                                   f"docs/{page.name}")
        for m in NUMBERED.finditer(text):
            page = DOCS / f"{m.group(1)}.md"
            if page.is_file() and not any(re.match(rf"{m.group(2)}[.)\s]", title)
                                          for title in headings(page)):
                missing.append(f"{where(path, text, m.start())}: no section {m.group(2)} in "
                               f"docs/{page.name}")
    assert not missing, "named sections that do not exist:\n" + "\n".join(missing)


def test_relative_markdown_links_resolve() -> None:
    broken: list[str] = []
    for page in markdown_pages():
        raw = page.read_text(encoding="utf-8")
        text = INLINE_CODE.sub("", FENCE.sub("", raw))
        for target in [*LINK.findall(text), *REFERENCE.findall(text)]:
            if re.match(r"[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith(("#", "/")):
                continue  # a URL (http:, mailto:), an anchor of this page, a server path
            file = target.split("#", 1)[0].split("?", 1)[0]
            if not (page.parent / file).exists():
                broken.append(f"{page.relative_to(ROOT)}: ({target})")
    assert not broken, "relative links to files that do not exist:\n" + "\n".join(broken)

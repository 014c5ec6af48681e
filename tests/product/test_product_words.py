"""The product speaks to its users: no file of it tells how it was made.

Measurement logs, numbered work items and who did what belong in git's
history, not in the README, the documentation, the code, its comments, the
CLI help or test names. The patterns are precise on purpose: "the live
session", "session" alone and "issue" as a verb are product words.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from conftest import ROOT

# Words of the making, matched case-insensitively.
PROCESS_WORDS = [
    r"\bsessions? #?\d+\b",                                  # "session 7"
    r"\b(first|second|third|fourth|fifth|sixth|seventh|eighth|ninth|tenth|\d+(st|nd|rd|th)) sessions?\b",
    r"\b(this|previous|last|next|earlier|later) session\b",  # "measured this session"
    r"\bsession's (start|end)\b",
    r"\bend of (the|this) session\b",
    r"\bthe lead\b",
    r"\blead's\b",
    r"\bdevelopers? #?\d+\b",                                # "developer 28"
    r"\b(other|another|two|three|the other) developers?\b",
    r"\bengineers?\b",
    r"\bissues?[ _#-]*\d+",                                  # "issue 13", "issue-8", "Issue 13s"
    r"\b(the|this|that|clutter|SIMD|shapes|laws) issue\b",  # "the issue asks", "(SIMD issue)"
    r"\bthe brief\b",
    r"\b(this|that|previous|next|last) round\b",
    r"\bthe round (that|before|after|which)\b",               # "the round that made it"
    r"\bround's\b",
    r"/work/",                                               # paths of the workplace
    r"\bsprints?\b",
    r"\bwt-[a-z]",                                          # work trees of branches
    r"\b(on|at|from) main (at|as of) [0-9a-f]{7}",              # "collided on main at 8cb98e0"
    r"\b(on|at) main at\b",                                   # "collided on main at 10.7 s"
    r"\bmain at [0-9a-f]{7}\b",                                # "(main at 8cb98e0)"
    # history told as the product's: what a rule or a build did before it changed
    r"\bthe rules? before\b",                                  # "The rules before."
    r"\b(on|in|of) the build before\b",                        # "On the build before this rule"
    r"\btoday's (main|build|code|kernel|planar|law)\b",         # "today's planar law"
    r"\bnone since(?=[;.,)])",                                 # "a first run; none since;"
    r"\b(the|an?) (earlier|previous) (\w+ )?(rules?|fix|fixes|plan|build|version|oracle|kernel)\b",
    r"\bit used to\b|(?<!is )(?<!are )(?<!be )used to (collide|decide|jump|be read)\b",  # "rounding used to"
]
# The contract's and style guide's names, matched as written (a quoted "SPEC" in a test's
# assertion is the check, not a citation).
PROCESS_NAMES = [r"\bSPEC\b(?!\")", r"\bSTYLE(\.md)?\b(?!\")", r"\bCEO\b"]

PATTERN = re.compile("|".join(PROCESS_WORDS), re.IGNORECASE)
NAMES = re.compile("|".join(PROCESS_NAMES))

PRODUCT = ["README.md", "CITATION.cff", "mkdocs.yml", "pyproject.toml", "Makefile", "MANIFEST.in",
           ".ci", "docs", "quadavoid_app", "tests", "benchmarks", "examples", "scenarios", "static"]
SKIP_DIRS = {"__pycache__", ".venv", "site", "node_modules", ".pytest_cache", ".mypy_cache", ".ruff_cache"}
BINARY = {".png", ".gif", ".ico", ".stl", ".obj", ".ply", ".glb", ".jpg", ".svg", ".parquet", ".pyc",
          ".sqlite3", ".mcap"}


def product_files() -> list[Path]:
    """Every text file of the product (this file excepted: it holds the patterns)."""
    out: list[Path] = []
    for name in PRODUCT:
        path = ROOT / name
        if path.is_file():
            out.append(path)
        elif path.is_dir():
            for f in sorted(path.rglob("*")):
                if (f.is_file() and f.suffix.lower() not in BINARY
                        and not SKIP_DIRS.intersection(f.relative_to(ROOT).parts)):
                    out.append(f)
    here = Path(__file__).resolve()
    return [f for f in out if f.resolve() != here]


def find_process_words(text: str) -> list[tuple[int, str]]:
    """(line number, the words) of each line of ``text`` that names the making."""
    hits = []
    for k, line in enumerate(text.splitlines(), 1):
        for pattern in (PATTERN, NAMES):
            m = pattern.search(line)
            if m:
                hits.append((k, m.group(0)))
                break
    return hits


@pytest.mark.parametrize("text", [
    "end of the seventh session, measured by the lead",
    "Issue 13s (seventh session): where a step goes",
    "as in issue-8 and issue 21",
    "developer 28 measured it in session 7",
    "other developers' work ran alongside",
    "10 M (clutter issue): met",
    "the round that made it",
    "collided on main at 10.7 s",
    "measured on main at 8cb98e0",
    "landed from the branch in wt-safety-brake",
    "the next sprint",
    "the domain rules of SPEC section 6",
    "**The rules before.** The first fired on a wall",
    "On the build before this rule, on the same cases, that U timed out",
    "today's planar law sees each section",
    "the only collisions of a first 1000-field run; none since; with",
    "Against the earlier grid oracle",
    "a tie that rounding used to decide",
])
def test_the_patterns_catch_the_words_of_the_making(text):
    assert find_process_words(text)


@pytest.mark.parametrize("text", [
    "the live session plays in real time",
    "GET /api/session says warming",
    "a session of the viewer",
    "the server issues a token; issue a POST to start a job",
    "Copyright (c) 2026 The quadavoid developers",
    'assert "SPEC" not in p.stdout',
    "rounded to 4 digits, the round trip of a file",
    "measures an older build and this one in one sitting",
    "the rule is used to decide which side",
])
def test_product_words_pass(text):
    assert not find_process_words(text)


def test_no_product_file_names_the_making():
    found = []
    for path in product_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        found += [f"{path.relative_to(ROOT)}:{k}: {words!r}" for k, words in find_process_words(text)]
    assert not found, "words of the making in the product:\n" + "\n".join(found)

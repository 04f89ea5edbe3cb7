"""README.md and docs/*.md have no dead relative link, and the README stays short.

A relative link (``[text](path)``, ``[text](path#anchor)``, ``[text](#anchor)``) must point to a
file or directory of the repository that a fresh clone has: present and not git-ignored (so
nothing under ``results/`` but its committed ``README.md``); an ``#anchor`` into a Markdown file
must name one of its headings (GitHub's heading ids, duplicates numbered ``-1``, ``-2``, ...).
Links inside code (fenced blocks, inline code spans) and HTML comments are not links.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import unicodedata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README_MAX_LINES = 200

LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?(?P<target>[^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
EXTERNAL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")  # http:, https:, mailto:, ...
FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(?P<text>.*?)\s*#*\s*$")
CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1")
COMMENT = re.compile(r"<!--.*?-->", re.S)


def pages(repo: Path = REPO) -> list[Path]:
    return [repo / "README.md", *sorted((repo / "docs").glob("*.md"))]


def _prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks, HTML comments blanked."""
    text = COMMENT.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    out, fenced = [], False
    for n, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((n, line))
    return out


def slug(heading: str) -> str:
    """GitHub's id of a heading: lower case, punctuation dropped, spaces to hyphens."""
    heading = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text only
    heading = heading.strip().lower()
    kept = [c for c in heading if c in " -_" or unicodedata.category(c)[0] in "LNM"]
    return "".join(kept).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for _, line in _prose_lines(path.read_text()):
        m = HEADING.match(line)
        if not m:
            continue
        base = slug(m.group("text"))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def links(path: Path) -> list[tuple[int, str]]:
    """(line number, target) of every relative link of a Markdown page."""
    out = []
    for n, line in _prose_lines(path.read_text()):
        for m in LINK.finditer(CODE_SPAN.sub("", line)):
            target = m.group("target")
            if not EXTERNAL.match(target) and not target.startswith("/"):
                out.append((n, target))
    return out


def _ignored(paths: list[Path], repo: Path) -> set[Path]:
    """The paths git ignores in ``repo`` (outside a git checkout: everything under results/
    but results/README.md, the one file of results/ the repository commits)."""
    if shutil.which("git") and (repo / ".git").exists():
        rel = "\n".join(os.path.relpath(p, repo) for p in paths)
        proc = subprocess.run(
            ["git", "-C", str(repo), "check-ignore", "--no-index", "--stdin"],
            input=rel,
            capture_output=True,
            text=True,
            check=False,
        )
        if proc.returncode in (0, 1):
            return {Path(os.path.normpath(repo / line)) for line in proc.stdout.splitlines() if line}
    results = repo / "results"
    return {p for p in paths if results in p.parents and p != results / "README.md"}


def dead_links(page: Path, repo: Path = REPO) -> list[str]:
    """Every relative link of ``page`` that a fresh clone of ``repo`` could not follow."""
    page = page.resolve()
    repo = repo.resolve()
    found = links(page)
    resolved = []
    for n, target in found:
        file_part, _, anchor = target.partition("#")
        dest = Path(os.path.normpath(page.parent / file_part)) if file_part else page
        resolved.append((n, target, dest, anchor))
    ignored = _ignored([d for _, _, d, _ in resolved if d.exists()], repo)
    problems = []
    where = os.path.relpath(page, repo)
    for n, target, dest, anchor in resolved:
        if repo != dest and repo not in dest.parents:
            problems.append(f"{where}:{n}: {target} points outside the repository")
        elif not dest.exists():
            problems.append(f"{where}:{n}: {target} does not exist")
        elif dest in ignored:
            problems.append(f"{where}:{n}: {target} is git-ignored (a fresh clone does not have it)")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            problems.append(f"{where}:{n}: {target}: no heading #{anchor} in {os.path.relpath(dest, repo)}")
    return problems


def test_readme_and_docs_have_no_dead_relative_link():
    assert (REPO / "docs").is_dir()
    problems = [p for page in pages() for p in dead_links(page)]
    assert not problems, "dead links:\n" + "\n".join(problems)


def test_readme_is_short():
    n = len((REPO / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES}); move the rest to docs/"


def test_readme_links_every_docs_page():
    readme = {Path(os.path.normpath(REPO / t.partition("#")[0])) for _, t in links(REPO / "README.md")}
    missing = [p.name for p in pages()[1:] if p not in readme]
    assert not missing, f"docs pages the README does not link: {missing}"


@pytest.mark.parametrize("git", [True, False], ids=["git", "no-git"])
def test_a_dead_link_is_caught(tmp_path, git):
    if git and not shutil.which("git"):
        pytest.skip("git is not installed")
    repo = tmp_path / "repo"
    (repo / "docs").mkdir(parents=True)
    (repo / "results").mkdir()
    (repo / "results" / "REPORT.md").write_text("# Report\n")
    (repo / "results" / "README.md").write_text("# Results\n")
    (repo / "docs" / "other.md").write_text("# Other\n\n## A section (`with_code`)\n\n## Twice\n\n## Twice\n")
    (repo / "code.py").write_text("")
    if git:
        subprocess.run(["git", "init", "-q", str(repo)], check=True)
        (repo / ".gitignore").write_text("results/*\n!results/README.md\n")
    page = repo / "README.md"
    page.write_text(
        "# Title\n\n## Local heading\n\n"
        "[ok](docs/other.md) [ok](docs/other.md#a-section-with_code) [ok](docs/other.md#twice-1)\n"
        "[ok](code.py) [ok](#local-heading) [ok](results/README.md) [ok](https://example.org/x)\n"
        "`[not a link](nowhere.md)`\n<!-- [not a link](nowhere.md) -->\n"
        "```\n[not a link](nowhere.md)\n```\n"
        "[dead](docs/missing.md)\n"
        "[ignored](results/REPORT.md)\n"
        "[bad anchor](docs/other.md#no-such-heading)\n"
        "[bad local anchor](#nowhere)\n"
        "[outside](../elsewhere.md)\n"
    )
    problems = dead_links(page, repo)
    joined = "\n".join(problems)
    assert len(problems) == 5, joined
    for target in ("docs/missing.md", "results/REPORT.md", "#no-such-heading", "#nowhere", "../elsewhere.md"):
        assert target in joined
    assert "nowhere.md" not in joined


def test_slug_matches_github():
    assert slug("Paper 000: sculpting") == "paper-000-sculpting"
    assert (
        slug("Which claims depend on the medium (`sculpt_media`)") == "which-claims-depend-on-the-medium-sculpt_media"
    )
    assert slug("Running on a cluster (SLURM)") == "running-on-a-cluster-slurm"
    assert slug("The simulators (`lfd.sim`)") == "the-simulators-lfdsim"

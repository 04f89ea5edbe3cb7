"""Copy generated tables into README.md and docs/*.md (never typed by hand).

Two kinds of marked block are filled in, in README.md and in every ``docs/*.md``:

    <!-- BEGIN file:<path> -->
    ...
    <!-- END file:<path> -->

is replaced with the content of ``<path>`` (a Markdown file the workflow generated, relative
to the repository root), its first-level heading dropped and its other headings demoted by
two levels; and

    <!-- BEGIN claims:<path> <path> ... -->
    ...
    <!-- END claims:<path> <path> ... -->

is replaced with one table ``claim | paper | ours | held`` gathered from the studies'
``claims.csv`` files (the README's results summary; the per-seed details of a task-outcome
verdict are left to the study's own table in docs/studies.md).

Links in a generated file are rewritten to work from the file they are copied into; a link to
a file under the git-ignored ``results/`` becomes plain text (the path in backquotes), so no
committed page links a file a fresh clone does not have.

    python workflow/scripts/update_readme.py [--check]
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BLOCK = re.compile(
    r"(<!-- BEGIN (?P<kind>file|claims):(?P<arg>[^\n]+?) -->\n)(?P<body>.*?)(<!-- END (?P=kind):(?P=arg) -->)",
    re.S,
)
LINK = re.compile(r"\[(?P<text>[^\]]*)\]\((?!https?://|/|#)(?P<target>[^)]+)\)")
RESULTS = REPO / "results"
COMMITTED_IN_RESULTS = {RESULTS / "README.md"}


def targets() -> list[Path]:
    """The pages that hold generated blocks: README.md and docs/*.md."""
    return [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def _shown(page: Path) -> str:
    return os.path.relpath(page, REPO)


def _ignored(path: Path) -> bool:
    """Whether a path lies in the git-ignored results/ (absent on a fresh clone)."""
    path = Path(os.path.normpath(path))
    return path not in COMMITTED_IN_RESULTS and (path == RESULTS or RESULTS in path.parents)


def _link(src_dir: Path, page_dir: Path, text: str, target: str) -> str:
    """One link of a generated file, as it must read on the page in ``page_dir``."""
    target, _, anchor = target.partition("#")
    dest = Path(os.path.normpath(src_dir / target))
    if _ignored(dest):
        shown = dest.relative_to(REPO).as_posix()
        return f"`{shown}`" if text in (Path(target).name, shown) else f"{text} (`{shown}`)"
    rel = os.path.relpath(dest, page_dir).replace(os.sep, "/")
    return f"[{text}]({rel}{'#' + anchor if anchor else ''})"


def render(path: Path, page: Path | None = None) -> str:
    """The file's Markdown, headings demoted, links rewritten to work from ``page``."""
    page_dir = (page or REPO / "README.md").parent.resolve()
    src_dir = path.parent.resolve()
    out = []
    for line in path.read_text().splitlines():
        line = LINK.sub(lambda m: _link(src_dir, page_dir, m.group("text"), m.group("target")), line)
        if line.startswith("# "):
            continue
        if line.startswith("#"):
            line = "##" + line
        out.append(line)
    return "\n".join(out).strip() + "\n"


def _drop_details(text: str) -> str:
    """``ours`` without its parenthesised per-seed details (groups holding a colon).

    "lr failed 5/5 (normal: diverged 0, ...; depth off by 35 % (median))" -> "lr failed 5/5";
    "lwpr (0.00843) < gwdl3 (0.0165)" is kept as it is.
    """
    out, i = [], 0
    while i < len(text):
        if text[i] == "(":
            depth, j = 0, i
            while j < len(text):
                depth += {"(": 1, ")": -1}.get(text[j], 0)
                if depth == 0:
                    break
                j += 1
            group = text[i : j + 1]
            if ":" in group:
                while out and out[-1] == " ":
                    out.pop()
                i = j + 1
                continue
            out.append(group)
            i = j + 1
            continue
        out.append(text[i])
        i += 1
    return "".join(out).strip()


def claims_table(paths: list[Path]) -> str:
    """One Markdown table ``claim | paper | ours | held`` over the rows of ``paths``."""
    rows = ["| claim | paper | ours | held |", "| --- | --- | --- | --- |"]
    for path in paths:
        with path.open(newline="") as fh:
            for r in csv.DictReader(fh):
                cells = [r["claim"], r["paper"], _drop_details(r["ours"]), f"**{r['held']}**"]
                rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(rows) + "\n"


def update(page: Path, missing: list[str]) -> tuple[str, str, int]:
    """(old text, new text, number of blocks) of one page."""
    text = page.read_text()

    def sub(m):
        if m.group("kind") == "file":
            paths = [m.group("arg")]
        else:
            paths = m.group("arg").split()
        absent = [p for p in paths if not (REPO / p).exists()]
        if absent:
            missing.extend(f"{p} (for {_shown(page)})" for p in absent)
            return m.group(0)
        if m.group("kind") == "file":
            body = render(REPO / paths[0], page)
        else:
            body = claims_table([REPO / p for p in paths])
        return m.group(1) + body + m.group(5)

    return text, BLOCK.sub(sub, text), len(BLOCK.findall(text))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a page is not up to date")
    ap.add_argument("pages", nargs="*", type=Path, help="pages to update (default: README.md and docs/*.md)")
    args = ap.parse_args(argv)
    pages = [p.resolve() for p in args.pages] or targets()
    missing: list[str] = []
    stale = []
    for page in pages:
        old, new, n = update(page, missing)
        if new == old:
            continue
        stale.append(page)
        if not args.check:
            page.write_text(new)
            print(f"update_readme: {_shown(page)} updated ({n} block(s))")
    for p in missing:
        print(f"update_readme: {p} does not exist yet (run the workflow first); block left as is", file=sys.stderr)
    if args.check:
        for page in stale:
            print(f"update_readme: {_shown(page)} is not up to date (run `make readme`)", file=sys.stderr)
        return 1 if stale else 0
    if not stale:
        print(f"update_readme: {len(pages)} page(s) already up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Copy generated tables into README.md (never typed by hand).

Replaces every block

    <!-- BEGIN file:<path> -->
    ...
    <!-- END file:<path> -->

with the content of ``<path>`` (a Markdown file the workflow generated), its
first-level heading dropped and its other headings demoted by two levels.

    python workflow/scripts/update_readme.py [--check]
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BLOCK = re.compile(r"(<!-- BEGIN file:(?P<path>[^ ]+) -->\n)(?P<body>.*?)(<!-- END file:(?P=path) -->)", re.S)


LINK = re.compile(r"\]\((?!https?://|/|#)([^)]+)\)")


def render(path: Path) -> str:
    """The file's Markdown, headings demoted, relative links rewritten to work from the README."""
    rel = path.parent.resolve().relative_to(REPO).as_posix()
    lines = path.read_text().splitlines()
    out = []
    for line in lines:
        line = LINK.sub(lambda m: f"]({rel}/{m.group(1)})", line)
        if line.startswith("# "):
            continue
        if line.startswith("#"):
            line = "##" + line
        out.append(line)
    return "\n".join(out).strip() + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if README.md is not up to date")
    ap.add_argument("--readme", default=str(REPO / "README.md"))
    args = ap.parse_args(argv)
    readme = Path(args.readme)
    text = readme.read_text()
    missing = []

    def sub(m):
        p = REPO / m.group("path")
        if not p.exists():
            missing.append(m.group("path"))
            return m.group(0)
        return m.group(1) + render(p) + m.group(4)

    new = BLOCK.sub(sub, text)
    for p in missing:
        print(f"update_readme: {p} does not exist yet (run the workflow first); block left as is", file=sys.stderr)
    if args.check:
        return 0 if new == text else 1
    readme.write_text(new)
    print(f"update_readme: {readme} updated ({len(BLOCK.findall(text))} block(s))")
    return 0


if __name__ == "__main__":
    sys.exit(main())

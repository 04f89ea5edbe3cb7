"""Render the bad-input table of docs/bad_input.md by running every case of tests/bad_input_cases.py.

    python workflow/scripts/bad_input_table.py          # writes results/bad_inputs.md
    python workflow/scripts/update_readme.py            # copies it into docs/bad_input.md
    python workflow/scripts/bad_input_table.py --check  # exit 1 if docs/bad_input.md's table is stale

``make readme`` runs the first two.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))

from bad_input_cases import CASES  # noqa: E402

DOC = REPO / "docs" / "bad_input.md"
OUT = REPO / "results" / "bad_inputs.md"


def table() -> str:
    """The table's Markdown (a first-level heading, then one row per case)."""
    rows = ["# Bad input", "", "| what the user did | what lfd says |", "| --- | --- |"]
    for case in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            try:
                case.run(Path(tmp))
                msg = "(no error: this is a bug)"
            except Exception as exc:  # noqa: BLE001 - we render any message
                text = f"{type(exc).__name__}: {exc}"
                cause = getattr(exc, "__cause__", None)
                # lfd's config messages replace Hydra's (lfd.cli_errors): the user sees only them
                if cause is not None and str(cause) not in text and type(exc).__name__ != "ConfigError":
                    text += f" ({str(cause)})"
                text = text.replace(tmp, "<dir>").replace(str(REPO), "<repo>").split("Config search path")[0]
                msg = " ".join(ln.strip() for ln in text.splitlines() if ln.strip())
        msg = msg.replace("|", "\\|")
        if len(msg) > 300:
            msg = msg[:297] + "..."
        rows.append(f"| {case.what} | `{msg}` |")
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--check", action="store_true", help=f"exit 1 if {DOC.relative_to(REPO)} does not show today's messages"
    )
    args = ap.parse_args(argv)
    text = table()
    if args.check:
        sys.path.insert(0, str(REPO / "workflow" / "scripts"))
        from update_readme import render  # noqa: E402 - a sibling script

        with tempfile.TemporaryDirectory() as tmp:
            fresh = Path(tmp) / "bad_inputs.md"
            fresh.write_text(text)
            body = render(fresh, DOC)
        if body not in DOC.read_text():
            print(f"bad_input_table: {DOC.relative_to(REPO)} is not up to date (run `make readme`)", file=sys.stderr)
            return 1
        return 0
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT} ({len(CASES)} cases)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

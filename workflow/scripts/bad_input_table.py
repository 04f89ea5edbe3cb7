"""Render the README's bad-input table by running every case of tests/bad_input_cases.py.

    python workflow/scripts/bad_input_table.py        # writes results/bad_inputs.md
    python workflow/scripts/update_readme.py          # copies it into README.md
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))

from bad_input_cases import CASES  # noqa: E402


def main() -> int:
    rows = ["# Bad input", "", "| what the user did | what lfd says |", "| --- | --- |"]
    for case in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            try:
                case.run(Path(tmp))
                msg = "(no error: this is a bug)"
            except Exception as exc:  # noqa: BLE001 - we render any message
                text = f"{type(exc).__name__}: {exc}"
                cause = getattr(exc, "__cause__", None)
                if cause is not None and str(cause) not in text:
                    text += f" ({str(cause)})"
                text = text.replace(tmp, "<dir>").replace(str(REPO), "<repo>").split("Config search path")[0]
                msg = " ".join(ln.strip() for ln in text.splitlines() if ln.strip())
        msg = msg.replace("|", "\\|")
        if len(msg) > 300:
            msg = msg[:297] + "..."
        rows.append(f"| {case.what} | `{msg}` |")
    out = REPO / "results" / "bad_inputs.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("\n".join(rows) + "\n")
    print(f"wrote {out} ({len(CASES)} cases)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

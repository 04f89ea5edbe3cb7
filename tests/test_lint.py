"""The tree is lint-clean and formatted, with the settings of pyproject.toml ([tool.ruff])."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff() -> list[str]:
    exe = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    if exe is None:
        pytest.skip("ruff is not installed (pip install -e '.[test]')")
    return [exe]


@pytest.mark.parametrize("args", [["check", "."], ["format", "--check", "."]], ids=["check", "format"])
def test_ruff_is_clean(args):
    r = subprocess.run([*_ruff(), *args], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, (
        f"ruff {' '.join(args)} reports:\n{r.stdout}{r.stderr}\nfix with `ruff check --fix .` / `ruff format .`"
    )


def test_ruff_sees_a_long_line(tmp_path):
    """The check is not vacuous: the project's settings flag a 121-character line and unsorted imports."""
    bad = tmp_path / "bad.py"
    bad.write_text("import sys\nimport os\n\nx = '" + "a" * 115 + "'\n")
    r = subprocess.run(
        [*_ruff(), "check", "--config", str(ROOT / "pyproject.toml"), "--output-format", "concise", str(bad)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    assert "E501" in r.stdout and "I001" in r.stdout and "F401" in r.stdout, r.stdout

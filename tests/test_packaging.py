"""The wheel is self-contained: ``conf/`` ships inside it, so a non-editable install works
outside the repository (``python -m lfd synth --cfg job`` composes the config)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_package_list_matches_the_source_tree():
    """pyproject lists the packages by hand (to map conf/ into lfd/conf): none may be missing."""
    from setuptools import find_packages

    tool = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    groups = {
        "lfd.conf." + d.relative_to(REPO / "conf").as_posix().replace("/", ".")
        for d in (REPO / "conf").rglob("*")
        if d.is_dir() and not d.name.startswith((".", "__"))
    }
    assert set(tool["packages"]) == set(find_packages(str(REPO), include=["lfd", "lfd.*"])) | {"lfd.conf"} | groups
    assert tool["package-dir"] == {"lfd.conf": "conf"}


def _run(cmd, cwd, env=None, timeout=600):
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{cmd} failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


def test_wheel_installs_and_composes_outside_the_repo(tmp_path):
    # build from a copy, so the build leaves nothing (build/, *.egg-info) in the working tree
    src = tmp_path / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("lfd", "conf"):
        shutil.copytree(REPO / name, src / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    dist = tmp_path / "dist"
    # no build isolation: the test extras pin a setuptools that builds the wheel offline
    _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist), str(src)],
        tmp_path,
    )
    (wheel,) = dist.glob("lfd-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    conf_files = {f"lfd/conf/{p.relative_to(REPO / 'conf').as_posix()}" for p in (REPO / "conf").rglob("*.yaml")}
    assert conf_files and conf_files <= names, sorted(conf_files - names)[:5]

    # a fresh venv holding only the wheel; the dependencies come from this interpreter's
    # site-packages through a .pth line (its own .pth files, e.g. an editable lfd, are not read)
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp_path)
    py = venv / "bin" / "python"
    _run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", "--no-index", str(wheel)],
        tmp_path,
    )
    purelib = Path(
        _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp_path).stdout.strip()
    )
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (purelib / "_lfd_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")

    run = tmp_path / "elsewhere"
    run.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LFD_CONF_DIR")}
    where = _run(
        [str(py), "-c", "import lfd, lfd.config; print(lfd.__file__); print(lfd.config.CONF_DIR)"], run, env
    ).stdout.split()
    assert Path(where[0]).is_relative_to(purelib), where  # the installed copy, not the checkout
    assert Path(where[1]) == purelib / "lfd" / "conf", where

    r = _run([str(py), "-m", "lfd", "synth", "--cfg", "job"], run, env)
    out = r.stdout
    for key in ("task:", "name: sculpt", "seed:", "paths:", "results_dir:"):
        assert key in out, out[-2000:]
    assert not (run / "results").exists()  # --cfg only prints

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
os.environ.setdefault("MPLBACKEND", "Agg")


import pytest  # noqa: E402

_USER_TRACKING_URI = os.environ.get("MLFLOW_TRACKING_URI")


@pytest.fixture(autouse=True)
def _no_leaked_tracking_uri():
    """No test may leave MLFLOW_TRACKING_URI behind for the next one's subprocesses."""
    yield
    if _USER_TRACKING_URI is None:
        os.environ.pop("MLFLOW_TRACKING_URI", None)
    else:
        os.environ["MLFLOW_TRACKING_URI"] = _USER_TRACKING_URI


_IMPORT_RECORDER = '''"""Records, at the exit of a python -m lfd process, the lfd modules it loaded.

Written by tests/conftest.py."""
import atexit
import json
import os
import sys


def _record():
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    out = os.environ.get("LFD_IMPORT_LOG")
    if not out or spec is None or spec.name != "lfd.__main__":
        return
    mods = {n: getattr(m, "__file__", None) for n, m in list(sys.modules.items()) if n == "lfd" or n.startswith("lfd.")}
    rec = {"argv": sys.argv, "stdout": os.readlink("/proc/self/fd/1"), "modules": mods}
    with open(os.path.join(out, f"{os.getpid()}.json"), "w") as f:
        json.dump(rec, f)


atexit.register(_record)
'''


@pytest.fixture(scope="session")
def ci_run(tmp_path_factory):
    """A copy of the repository in which the workflow ran on the `ci` profile."""
    from helpers import copy_repo, run_snakemake

    wd = copy_repo(tmp_path_factory.mktemp("wf"))
    # every python -m lfd process of the run records the lfd modules it loaded (at its exit,
    # in .ci-imports/<pid>.json), for tests/test_code_inputs.py to compare with its job's inputs
    hook = wd / ".ci-hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_IMPORT_RECORDER)
    (wd / ".ci-imports").mkdir()
    path = os.pathsep.join(p for p in (str(hook), os.environ.get("PYTHONPATH", "")) if p)
    r = run_snakemake(wd, env={"PYTHONPATH": path, "LFD_IMPORT_LOG": str(wd / ".ci-imports")})
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    return wd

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


@pytest.fixture(scope="session")
def ci_run(tmp_path_factory):
    """A copy of the repository in which the workflow ran on the `ci` profile."""
    from test_workflow import _copy_repo, _snakemake

    wd = _copy_repo(tmp_path_factory.mktemp("wf"))
    r = _snakemake(wd)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    return wd

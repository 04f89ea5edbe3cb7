"""The loopback MLflow server used by `make mlflow-check` and the browser tests."""

import urllib.request

import pytest

from lfd.mlflow_server import get_json, loopback_server

pytestmark = pytest.mark.workflow


def test_server_answers_and_is_gone_after_the_block(tmp_path):
    with loopback_server(f"sqlite:///{tmp_path / 'store.db'}", cwd=tmp_path) as base:
        names = [
            e["name"] for e in get_json(base + "/api/2.0/mlflow/experiments/search", {"max_results": 10})["experiments"]
        ]
        assert names == ["Default"]  # a fresh store holds only MLflow's default experiment
    with pytest.raises(OSError):  # the whole process group was stopped: nothing listens any more
        urllib.request.urlopen(base + "/health", timeout=5)


def test_a_server_that_cannot_start_is_reported(tmp_path):
    with pytest.raises(RuntimeError, match="exited with code"):
        with loopback_server("nosuchscheme://store", cwd=tmp_path, timeout_s=120):
            pass

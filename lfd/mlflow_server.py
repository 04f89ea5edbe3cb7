"""A local ``mlflow server`` on loopback, for browsing and checking a store.

Used by ``make mlflow-check`` (``workflow/scripts/mlflow_check.py``) and by the tests that
browse a store the way a user would. The server runs in its own process group and is stopped
by that group's id, so its uvicorn worker never outlives it.

``python -m lfd.mlflow_server`` (``make mlflow-ui``) prints the URLs a researcher opens, the
experiments list in MLflow 3's model-training view and, per study, its cells view and its table
(:func:`study_urls`), then runs ``mlflow ui`` on the store.

Examples
--------
>>> with loopback_server("sqlite:///results/mlflow.db") as base:  # doctest: +SKIP
...     get_json(base + "/api/2.0/mlflow/experiments/search", {"max_results": 10})
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["free_port", "get_json", "headless_chromium_flags", "loopback_server", "study_urls", "main"]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free when asked."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get_json(url: str, data: dict | None = None, timeout: float = 60.0) -> dict:
    """GET ``url`` (or POST ``data`` as JSON) and decode the JSON reply (``{}`` when empty)."""
    req = urllib.request.Request(
        url, data=json.dumps(data).encode() if data is not None else None, headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=timeout) as r:
        return json.loads(r.read().decode() or "{}")


@contextmanager
def loopback_server(
    backend_uri: str, *, cwd: str | Path | None = None, env: dict | None = None, timeout_s: float = 180.0
) -> Iterator[str]:
    """Run ``mlflow server`` on 127.0.0.1 against ``backend_uri``; yield its base URL.

    Parameters
    ----------
    backend_uri : str
        The backend store, e.g. ``"sqlite:///results/mlflow.db"``.
    cwd : path, optional
        Working directory of the server (relative artifact locations resolve from it).
    env : dict, optional
        Environment of the server (default: this process's). Telemetry and job execution
        are switched off.
    timeout_s : float
        Seconds to wait for ``/health`` to answer ``OK``.

    Raises
    ------
    RuntimeError
        If the server exits or is not healthy within ``timeout_s``.
    """
    port = free_port()
    env = dict(
        os.environ if env is None else env, MLFLOW_DISABLE_TELEMETRY="true", MLFLOW_SERVER_ENABLE_JOB_EXECUTION="false"
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mlflow",
            "server",
            "--backend-store-uri",
            backend_uri,
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--workers",
            "1",
        ],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                with urllib.request.urlopen(base + "/health", timeout=5) as r:
                    if r.read().decode().strip() == "OK":
                        break
            except OSError:
                pass
            if proc.poll() is not None:
                raise RuntimeError(
                    f"mlflow server exited with code {proc.returncode} before it was healthy "
                    f"(backend {backend_uri}); run it by hand to see why"
                )
            if time.monotonic() > deadline:
                raise RuntimeError(f"mlflow server on {base} was not healthy within {timeout_s:.0f} s")
            time.sleep(0.5)
        yield base
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)  # the whole group: the CLI and its uvicorn worker
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        except ProcessLookupError:
            pass


def headless_chromium_flags(
    user_data_dir: str | Path, virtual_time_ms: int = 20_000, window: tuple[int, int] = (1400, 900)
) -> list[str]:
    """Flags for Debian's ``chromium`` to render a page headless, without sandbox, GPU or network chatter.

    ``virtual_time_ms`` lets the MLflow single-page app finish its REST calls before a
    ``--screenshot`` or ``--dump-dom`` is taken. ``window`` is (width, height) in pixels: the
    runs table renders only the rows that fit, so read a long table through a tall window.
    """
    return [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-dev-shm-usage",
        f"--user-data-dir={user_data_dir}",
        f"--window-size={window[0]},{window[1]}",
        f"--virtual-time-budget={virtual_time_ms}",
        "--hide-scrollbars",
    ]


def study_urls(backend_uri: str, base: str = "http://127.0.0.1:5000") -> list[tuple[str, str, str | None]]:
    """(study, cells view URL, study table URL or None) of every study with a cell run, by name.

    Read from the store directly (no server needed); the URLs point at ``base``.
    """
    from mlflow import MlflowClient

    from .tracking import study_page_url, study_table_url

    client = MlflowClient(backend_uri)
    out = []
    for e in sorted(client.search_experiments(), key=lambda e: e.name):
        parent = client.search_runs([e.experiment_id], "tags.`lfd.role` = 'parent'", max_results=1)
        if not parent or not client.search_runs([e.experiment_id], "tags.`lfd.role` = 'cell'", max_results=1):
            continue
        tables = [f.path for f in client.list_artifacts(parent[0].info.run_id, "files") if f.path.endswith(".md")]
        tables = sorted(tables, key=lambda p: (Path(p).name.startswith("claims"), p))
        table = study_table_url(e.experiment_id, parent[0].info.run_id, Path(tables[0]).name, base) if tables else None
        out.append((e.name, study_page_url(e.experiment_id, base), table))
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the model-training URL and each study's pages, then run ``mlflow ui`` (until Ctrl-C)."""
    import argparse

    from .tracking import ui_url

    ap = argparse.ArgumentParser(prog="python -m lfd.mlflow_server", description=main.__doc__)
    ap.add_argument("--backend-store-uri", default="sqlite:///results/mlflow.db")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=5000)
    args = ap.parse_args(argv)
    if (
        args.backend_store_uri.startswith("sqlite:///")
        and not Path(args.backend_store_uri[len("sqlite:///") :]).exists()
    ):
        print(
            f"{args.backend_store_uri} does not exist: run the workflow first (make reproduce or make ci-workflow)",
            file=sys.stderr,
        )
        return 2
    base = f"http://{args.host}:{args.port}"
    print(f"MLflow, model-training view (open this): {ui_url(base)}")
    for study, view, table in study_urls(args.backend_store_uri, base):
        print(f"  {study:22s} cells: {view}")
        if table:
            print(f"  {'':22s} table: {table}")
    sys.stdout.flush()
    env = dict(os.environ, MLFLOW_DISABLE_TELEMETRY="true", MLFLOW_SERVER_ENABLE_JOB_EXECUTION="false")
    return subprocess.call(
        [
            sys.executable,
            "-m",
            "mlflow",
            "ui",
            "--backend-store-uri",
            args.backend_store_uri,
            "--host",
            args.host,
            "--port",
            str(args.port),
        ],
        env=env,
    )


if __name__ == "__main__":
    sys.exit(main())

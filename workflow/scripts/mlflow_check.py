"""Check an lfd MLflow store as a user would browse it: every study, its cells and its tables.

Starts ``mlflow server`` on 127.0.0.1 (in its own process group, stopped by that group's id)
against ``results/mlflow.db``. Through the REST API it counts, per study (one MLflow experiment
each), the finished cell runs and compares them with the cells on disk
(``results/<study>/*/{results,errors,table1}.csv``), and lists the files logged to the study's
parent run (its tables and figures). With Debian's ``chromium`` it also opens each study's page as
a person would, headless: the experiment's runs page in the saved view ``cells`` (what
``lfd.tracking.publish_study_page`` writes), saves a screenshot to ``results/mlflow_ui/<study>.png``
and reads the rendered page (``--dump-dom``): the row of a known cell (the first by name) must show
its method, scene, seed and main-metric values, every method of the study must have a row, and the
study's table must be on the page (the experiment's description) and on the study run's overview
(screenshot ``results/mlflow_ui/<study>_table.png``).

Usage::

    python workflow/scripts/mlflow_check.py [--results results] [--no-browser] [--page STUDY ...] [--publish]

``--publish`` first writes the pages of every study that has a study run (what its aggregate job
does since the pages exist; a store logged before needs it once). It only sets tags.

Prints one row per study (and, with the browser, what each page showed) and exits 1 if a study's
cells on disk and in MLflow disagree or a page does not show them.
"""

from __future__ import annotations

import argparse
import html
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
from contextlib import ExitStack
from html.parser import HTMLParser
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from lfd.mlflow_server import get_json as _get, headless_chromium_flags, loopback_server  # noqa: E402
from lfd.tracking import CELLS_VIEW, UI_MODE, study_page_url  # noqa: E402

CELL_FILES = ("results.csv", "errors.csv", "table1.csv")


def _search(base: str, exp_id: str, filt: str) -> list[dict]:
    runs, token = [], None
    while True:
        body = {"experiment_ids": [exp_id], "filter": filt, "max_results": 1000, "run_view_type": "ACTIVE_ONLY"}
        if token:
            body["page_token"] = token
        out = _get(base + "/api/2.0/mlflow/runs/search", body)
        runs += out.get("runs", [])
        token = out.get("next_page_token")
        if not token:
            return runs


def _artifacts(base: str, run_id: str, path: str = "files") -> list[str]:
    url = f"{base}/api/2.0/mlflow/artifacts/list?run_id={run_id}&path={path}"
    try:
        return sorted(Path(f["path"]).name for f in _get(url).get("files", []))
    except OSError:
        return []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="results", help="results directory holding mlflow.db (default: results)")
    ap.add_argument("--no-browser", action="store_true", help="skip the Chromium screenshots")
    ap.add_argument("--page", action="append", metavar="STUDY",
                    help="open only these studies' pages in the browser (repeatable; default: every study)")
    ap.add_argument("--publish", action="store_true",
                    help="first write each study's page (description, saved view 'cells'; tags only) into the store")
    args = ap.parse_args(argv)
    res = Path(args.results).resolve()
    db = res / "mlflow.db"
    if not db.exists():
        print(f"mlflow_check: {db} not found: run the workflow first (snakemake)", file=sys.stderr)
        return 2
    if args.publish:
        _publish(f"sqlite:///{db}")
    chromium = None if args.no_browser else (shutil.which("chromium") or shutil.which("chromium-browser"))
    with ExitStack() as stack:
        try:
            base = stack.enter_context(loopback_server(f"sqlite:///{db}", cwd=res.parent))
        except RuntimeError as exc:  # the server did not start
            print(f"mlflow_check: {exc}", file=sys.stderr)
            return 2
        return _check(base, res, chromium, args.page)


def _publish(uri: str) -> None:
    from mlflow import MlflowClient

    from lfd.tracking import publish_study_page

    client = MlflowClient(uri)
    for e in client.search_experiments():
        runs = client.search_runs([e.experiment_id], "tags.`lfd.role` = 'parent'", max_results=1)
        if runs:
            publish_study_page(uri, e.experiment_id, runs[0].data.tags.get("lfd.study", e.name), runs[0].info.run_id)
            print(f"published the page of {e.name}")


def _chromium(chromium: str, url: str, *args: str, window: tuple[int, int] = (1600, 1000)) -> str:
    """Run headless Chromium on ``url`` with ``args``; its stdout (the DOM with ``--dump-dom``)."""
    with tempfile.TemporaryDirectory() as prof:
        flags = [*headless_chromium_flags(prof, virtual_time_ms=25_000, window=window), *args]
        return subprocess.run([chromium, *flags, url], capture_output=True, text=True, timeout=240).stdout


class _Rows(HTMLParser):
    """Text of the runs table's rows by run id (a row is split over the grid's pinned and scrolled parts)."""

    def __init__(self):
        super().__init__()
        self.rows: dict[str, list[str]] = {}
        self._stack: list[str | None] = []

    def handle_starttag(self, tag, attrs):
        if tag in ("br", "img", "input", "meta", "link", "hr", "path", "circle", "rect", "line"):
            return
        a = dict(attrs)
        self._stack.append(a.get("row-id") if a.get("role") == "row" else None)

    def handle_endtag(self, tag):
        if self._stack and tag not in ("br", "img", "input", "meta", "link", "hr", "path", "circle", "rect", "line"):
            self._stack.pop()

    def handle_data(self, data):
        rid = next((r for r in reversed(self._stack) if r), None)
        if rid and data.strip():
            self.rows.setdefault(rid, []).append(data.strip())


def _text(dom: str) -> str:
    t = re.sub(r"<(script|style)\b.*?</\1>", " ", dom, flags=re.S)
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", " ", t)))


def _shows_value(text: str, value: float) -> bool:
    """``value`` is one of the numbers in ``text`` (the grid prints JavaScript's shortest repr)."""
    nums = re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text)
    return any(math.isclose(float(n), value, rel_tol=1e-9, abs_tol=1e-300) for n in nums)


def _page_check(chromium: str, base: str, exp: dict, cells: list[dict], study_run_id: str | None,
                shot: Path) -> tuple[bool, str]:
    """Open the study's cells view as a person would; does the page show the cells and the table?"""
    url = study_page_url(exp["experiment_id"], base)
    _chromium(chromium, url, f"--screenshot={shot}")
    dom = _chromium(chromium, url, "--dump-dom", window=(1600, 4000))  # tall: the grid renders only visible rows
    text = _text(dom)
    tags = {t["key"]: t["value"] for t in exp.get("tags", [])}
    view = json.loads(json.loads(tags.get(f"mlflow.sharedViewState.{CELLS_VIEW}", "{}")).get("state", "{}"))
    metrics = [c[len("metrics.`"):-1] for c in view.get("selectedColumns", []) if c.startswith("metrics.`")]
    if not view:
        return False, (f"no saved view '{CELLS_VIEW}' on the experiment: the store was logged before the pages existed; "
                       "write them with --publish (make mlflow-check MLFLOW_CHECK_ARGS=--publish)")
    problems = []
    if not shot.exists() or shot.stat().st_size < 10_000:
        problems.append("no screenshot")
    rows = _Rows()
    rows.feed(dom)
    ctag = lambda r: {t["key"]: t["value"] for t in r["data"].get("tags", [])}  # noqa: E731
    known = min(cells, key=lambda r: r["info"]["run_name"])
    kt, km = ctag(known), {m["key"]: m["value"] for m in known["data"].get("metrics", [])}
    row = " ".join(rows.rows.get(known["info"]["run_id"], []))
    shown = [f"{known['info']['run_name']!r}"]
    if not row:
        problems.append(f"cell {known['info']['run_name']} has no row")
    for k in ("method", "scene", "seed"):
        if kt.get(k) is None or kt[k] not in row:
            problems.append(f"its {k} {kt.get(k)!r} is not in its row")
        else:
            shown.append(f"{k}={kt[k]}")
    for m in metrics[:3]:
        if m in km and _shows_value(row, km[m]):
            shown.append(f"{m}={km[m]:.6g}")
        elif m in km:
            problems.append(f"its {m} = {km[m]!r} is not in its row")
    if not any(m in km for m in metrics):
        problems.append(f"none of the view's metrics {metrics} is logged by the cell")
    first = sorted(cells, key=lambda r: r["info"]["run_name"])[:100]  # the runs table's first page
    methods = sorted({ctag(r).get("method", "?") for r in first})
    missing = sorted(set(methods) - {ctag(r).get("method") for r in first if r["info"]["run_id"] in rows.rows})
    if missing:
        problems.append(f"methods without a row: {missing}")
    # the study's table: the experiment's description (above the runs) and the study run's overview
    note = tags.get("mlflow.note.content", "")
    heading = next((ln.lstrip("#").strip() for ln in note.splitlines() if ln.startswith("#")), None)
    if heading is not None and study_run_id:
        heading = re.sub(r"[*`]", "", heading)
        run_url = f"{base}/#/experiments/{exp['experiment_id']}/runs/{study_run_id}?{UI_MODE}"
        _chromium(chromium, run_url, f"--screenshot={shot.with_name(shot.stem + '_table.png')}")
        run_text = _text(_chromium(chromium, run_url, "--dump-dom", window=(1600, 4000)))
        for where, t in (("runs page", text), ("study run's overview", run_text)):
            if heading not in t:
                problems.append(f"the study's table ({heading!r}) is not on the {where}")
        if heading in text and heading in run_text:
            shown.append(f"table {heading!r} (runs page and study run)")
    msg = (f"methods {', '.join(methods)}; row of " + ", ".join(shown)) if not problems else "; ".join(problems)
    return not problems, msg


def _check(base: str, res: Path, chromium: str | None, pages_of: list[str] | None = None) -> int:
    """Print one row per study; the number of studies whose cells on disk and in MLflow differ."""
    bad, pages = 0, []
    exps = _get(base + "/api/2.0/mlflow/experiments/search", {"max_results": 1000}).get("experiments", [])
    print(f"{'study':22s} {'cells on disk':>13s} {'finished runs':>13s}  parent-run files")
    for e in sorted(exps, key=lambda e: e["name"]):
        if e["name"] == "Default":
            continue
        study_dir = res / e["name"]
        on_disk = sum(1 for d in study_dir.glob("*") if d.is_dir() and any((d / f).exists() for f in CELL_FILES))
        cells = _search(base, e["experiment_id"], "tags.`lfd.role` = 'cell' and attributes.status = 'FINISHED'")
        parents = _search(base, e["experiment_id"], "tags.`lfd.role` = 'parent'")
        files = _artifacts(base, parents[0]["info"]["run_id"]) if parents else []
        tables = [f for f in files if f.endswith((".md", ".csv"))]
        flag = "" if on_disk == len(cells) else "   <-- differ"
        bad += bool(flag)
        print(f"{e['name']:22s} {on_disk:13d} {len(cells):13d}  {', '.join(tables) or '-'}{flag}")
        if chromium and cells and (not pages_of or e["name"] in pages_of):
            shot = res / "mlflow_ui" / f"{e['name']}.png"
            shot.parent.mkdir(exist_ok=True)
            shot.unlink(missing_ok=True)
            ok, msg = _page_check(chromium, base, e, cells, parents[0]["info"]["run_id"] if parents else None, shot)
            pages.append(f"  {e['name']:22s} {'page shows' if ok else 'PAGE LACKS'}: {msg}")
            bad += not ok
    if chromium:
        print("\n".join(["pages (the cells view of each study, as a person opens it):", *pages]))
        print(f"screenshots: {res / 'mlflow_ui'}/<study>.png; a study's page: "
              f"http://127.0.0.1:5000{study_page_url('<experiment id>')} (make mlflow-ui)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""Check an lfd MLflow store as a user would browse it: every study, its cells, its table and its figures.

Starts ``mlflow server`` on 127.0.0.1 (in its own process group, stopped by that group's id)
against ``results/mlflow.db``. Through the REST API it counts, per study (one MLflow experiment
each), the finished cell runs and compares them with the cells on disk
(``results/<study>/*/{results,errors,table1}.csv``), lists the files logged to the study run (its
tables and figures), and checks the store: every listed experiment has cell runs (a study that has
not run has none), no run is left in the deleted stage and no artifact folder outlives its run (a
rerun deletes the replaced run for good), every cell run has a description and a figure.

With Debian's ``chromium`` (headless) it opens the pages a person opens, saves a screenshot of each
under ``results/mlflow_check/`` and reads the rendered page (``--dump-dom``):

* ``home.png``: the URL ``make mlflow-ui`` prints (:func:`lfd.tracking.ui_url`) shows the experiments
  list in the model-training view, not the GenAI welcome page, with every study that ran and each
  description's first line as plain text (no markdown);
* ``<study>.png``: the study's cells view (the link of ``make mlflow-ui`` and of the description): the
  row of a known cell (the first by name) shows its method, scene, seed and main-metric values,
  every method of the study has a row, and the description's first line names the metrics' units;
* ``<study>_table.png``: the study's table rendered (a markdown table) on the study run's page;
* ``<study>_cell.png``: the known cell run's figure shown on its page.

Usage::

    python workflow/scripts/mlflow_check.py [--results results] [--no-browser] [--page STUDY ...] [--publish]

``--publish`` first writes the pages of every study that has a study run (what its aggregate job
does since the pages exist; a store logged before needs it once). It only sets tags.

Prints one row per study, the store's checks and (with the browser) what each page showed, and exits
1 if a study's cells on disk and in MLflow disagree, a check fails or a page does not show its part.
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
from lfd.mlflow_server import get_json as _get  # noqa: E402
from lfd.mlflow_server import headless_chromium_flags, loopback_server
from lfd.tracking import CELLS_VIEW, study_page_url, study_table_url, ui_url  # noqa: E402

SHOTS = "mlflow_check"  # screenshots under results/<SHOTS>/
_MARKUP = re.compile(r"\*\*|`|\]\(|^#|\|")  # markdown a plain-text line must not show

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


def _all_artifacts(base: str, run_id: str, path: str = "") -> list[str]:
    """Every artifact path of a run (recursively)."""
    url = f"{base}/api/2.0/mlflow/artifacts/list?run_id={run_id}" + (f"&path={path}" if path else "")
    try:
        files = _get(url).get("files", [])
    except OSError:
        return []
    out = []
    for f in files:
        out += _all_artifacts(base, run_id, f["path"]) if f.get("is_dir") else [f["path"]]
    return out


def _tags(entity: dict) -> dict[str, str]:
    return {t["key"]: t["value"] for t in (entity.get("data", entity)).get("tags", [])}


def _first_paragraph(note: str) -> str:
    return note.strip().split("\n\n")[0].strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="results", help="results directory holding mlflow.db (default: results)")
    ap.add_argument("--no-browser", action="store_true", help="skip the Chromium screenshots")
    ap.add_argument(
        "--page",
        action="append",
        metavar="STUDY",
        help="open only these studies' pages in the browser (repeatable; default: every study)",
    )
    ap.add_argument(
        "--publish",
        action="store_true",
        help="first write each study's page (description, saved view 'cells'; tags only) into the store",
    )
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


def _shot_and_text(chromium: str, url: str, shot: Path, window: tuple[int, int] = (1600, 1000)) -> tuple[str, str]:
    """Screenshot ``url`` to ``shot``; the rendered DOM and its text."""
    dom = _chromium(chromium, url, f"--screenshot={shot}", "--dump-dom", window=window)
    return dom, _text(dom)


def _home_check(chromium: str, base: str, shots: Path, exps: list[dict]) -> tuple[bool, str]:
    """The URL `make mlflow-ui` prints: the experiments list in the model-training view, plain descriptions."""
    shot = shots / "home.png"
    dom, text = _shot_and_text(chromium, ui_url(base), shot)
    problems = []
    if "Welcome to MLflow" in text:
        problems.append("it opens MLflow's welcome page, not the experiments list")
    if "Search experiments" not in dom:
        problems.append("no experiments list on the page")
    names = [e["name"] for e in exps if e["name"] != "Default"]
    missing = [n for n in names if n not in text]
    if missing:
        problems.append(f"experiments not listed: {missing}")
    marked = []
    for e in exps:
        first = _first_paragraph(_tags(e).get("mlflow.note.content", ""))
        if e["name"] == "Default" or not first:
            continue
        if _MARKUP.search(first):
            marked.append(e["name"])
        elif re.sub(r"\s+", " ", first)[:60] not in text:
            problems.append(f"the list does not show the description of {e['name']}")
    if marked:
        problems.append(f"descriptions whose first line is markdown, shown raw in the list: {marked}")
    if not shot.exists() or shot.stat().st_size < 10_000:
        problems.append("no screenshot")
    ok = f"the experiments list (model-training view) with {len(names)} studies, their descriptions as plain text"
    return not problems, ok if not problems else "; ".join(problems)


def _page_check(
    chromium: str, base: str, exp: dict, cells: list[dict], study_run_id: str | None, shots: Path
) -> tuple[bool, str]:
    """Open the study's pages as a person would: its cells view, its table, a cell's figure."""
    name = exp["name"]
    shot = shots / f"{name}.png"
    url = study_page_url(exp["experiment_id"], base)
    _chromium(chromium, url, f"--screenshot={shot}")
    dom = _chromium(chromium, url, "--dump-dom", window=(1600, 4000))  # tall: the grid renders only visible rows
    text = _text(dom)
    tags = _tags(exp)
    view = json.loads(json.loads(tags.get(f"mlflow.sharedViewState.{CELLS_VIEW}", "{}")).get("state", "{}"))
    metrics = [c[len("metrics.`") : -1] for c in view.get("selectedColumns", []) if c.startswith("metrics.`")]
    if not view:
        return False, (
            f"no saved view '{CELLS_VIEW}' on the experiment: the store was logged before the pages existed; "
            "write them with --publish (make mlflow-check MLFLOW_CHECK_ARGS=--publish)"
        )
    problems = []
    if not shot.exists() or shot.stat().st_size < 10_000:
        problems.append("no screenshot")
    rows = _Rows()
    rows.feed(dom)
    known = min(cells, key=lambda r: r["info"]["run_name"])
    kt, km = _tags(known), {m["key"]: m["value"] for m in known["data"].get("metrics", [])}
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
    methods = sorted({_tags(r).get("method", "?") for r in first})
    missing = sorted(set(methods) - {_tags(r).get("method") for r in first if r["info"]["run_id"] in rows.rows})
    if missing:
        problems.append(f"methods without a row: {missing}")
    # the description's first line (shown above the runs before "expand"): plain, with the metrics' units
    note = tags.get("mlflow.note.content", "")
    head = _first_paragraph(note)
    if _MARKUP.search(head) or head[:60] not in text:
        problems.append(f"the description's first line is not shown as plain text: {head[:80]!r}")
    elif metrics and not re.search(re.escape(metrics[0]) + r" \([^)]+\)", head):
        problems.append(f"the description's first line gives no unit for {metrics[0]}")
    else:
        unit = re.search(re.escape(metrics[0]) + r" \(([^)]+)\)", head) if metrics else None
        shown.append("units in the description" + (f" ({metrics[0]} in {unit.group(1)})" if unit else ""))
    # the study's table, rendered on the study run's page (the description's link)
    heading = next((ln.lstrip("#").strip() for ln in note.splitlines() if ln.startswith("# ")), None)
    table = re.search(r"files/([^)\s?]+\.md)", note)
    if study_run_id and heading and table:
        heading = re.sub(r"[*`]", "", heading)
        body = [ln for ln in note.splitlines() if ln.startswith("|") and not re.match(r"^\|[\s:|-]+\|$", ln)]
        cell = next((c.strip() for c in (body[1].strip("|").split("|") if len(body) > 1 else [])[1:] if c.strip()), "")

        def rendered(dom: str, text: str) -> bool:
            return heading in text and 'role="cell"' in dom and re.sub(r"[*`]", "", cell) in text

        url = study_table_url(exp["experiment_id"], study_run_id, table.group(1), base)
        tdom, ttext = _shot_and_text(chromium, url, shots / f"{name}_table.png")
        if not rendered(tdom, ttext):  # the artifact viewer fetches the file after the page: on a busy
            tdom, ttext = _shot_and_text(chromium, url, shots / f"{name}_table.png")  # machine, look once more
        if not rendered(tdom, ttext):
            problems.append(f"the study's table {table.group(1)} ({heading!r}) is not rendered on the study run's page")
        else:
            shown.append(f"table {heading!r} rendered ({table.group(1)}, a cell {cell!r})")
        if heading not in text:
            problems.append(f"the study's table ({heading!r}) is not in the experiment's description")
    else:
        problems.append("no study table in the experiment's description")
    # the known cell's figure, on its run's page
    figs = [f for f in _all_artifacts(base, known["info"]["run_id"]) if f.endswith(".png")]
    if figs:
        run_page = f"{base}/#/experiments/{exp['experiment_id']}/runs/{known['info']['run_id']}"
        run_url = f"{run_page}/artifacts/{figs[0]}?{ui_url().split('?')[1]}"
        fdom, _ = _shot_and_text(chromium, run_url, shots / f"{name}_cell.png")
        if "<img" not in fdom or Path(figs[0]).name not in fdom:
            problems.append(f"the figure {figs[0]} of cell {known['info']['run_name']} is not shown on its page")
        else:
            shown.append(f"figure {figs[0]} on the cell's page")
    else:
        problems.append(f"cell {known['info']['run_name']} has no figure")
    msg = (f"methods {', '.join(methods)}; row of " + ", ".join(shown)) if not problems else "; ".join(problems)
    return not problems, msg


def _store_checks(
    base: str, res: Path, exps: list[dict], cells_of: dict[str, list[dict]]
) -> list[tuple[str, bool, str]]:
    """(name, ok, detail) of the checks on the store itself."""
    out = []
    empty = [e["name"] for e in exps if e["name"] != "Default" and not cells_of.get(e["name"])]
    out.append(
        (
            "every listed study has run",
            not empty,
            f"experiments without a cell run: {empty}"
            if empty
            else f"{sum(1 for e in exps if e['name'] != 'Default')} experiments, each with its cells",
        )
    )
    deleted, orphans = 0, []
    for e in exps:
        deleted += len(_search_view(base, e["experiment_id"], "DELETED_ONLY"))
        live = {r["info"]["run_id"] for r in _search_view(base, e["experiment_id"], "ALL")}
        folder = res / "mlartifacts" / e["name"]
        if folder.is_dir():
            orphans += [f"{e['name']}/{d.name}" for d in folder.iterdir() if d.is_dir() and d.name not in live]
    out.append(
        (
            "reruns leave nothing behind",
            not deleted and not orphans,
            f"{deleted} runs in the deleted stage, {len(orphans)} artifact folders without a run"
            + (f" ({', '.join(orphans[:3])})" if orphans else ""),
        )
    )
    bare, plain = [], []
    for name, cells in cells_of.items():
        for r in cells:
            if not any(f.endswith(".png") for f in _all_artifacts(base, r["info"]["run_id"])):
                bare.append(f"{name}/{r['info']['run_name']}")
            if not _tags(r).get("mlflow.note.content"):
                plain.append(f"{name}/{r['info']['run_name']}")
    n = sum(len(c) for c in cells_of.values())
    out.append(
        (
            "every cell run has a figure and a description",
            not bare and not plain,
            f"{n} cell runs; without a figure: {bare[:4]}{' …' if len(bare) > 4 else ''} ({len(bare)}), "
            f"without a description: {len(plain)}"
            if bare or plain
            else f"{n} cell runs, each with both",
        )
    )
    return out


def _search_view(base: str, exp_id: str, view: str) -> list[dict]:
    body = {"experiment_ids": [exp_id], "max_results": 1000, "run_view_type": view}
    return _get(base + "/api/2.0/mlflow/runs/search", body).get("runs", [])


def _check(base: str, res: Path, chromium: str | None, pages_of: list[str] | None = None) -> int:
    """Print one row per study, the store's checks and the pages; the number of failures."""
    bad, pages = 0, []
    exps = _get(base + "/api/2.0/mlflow/experiments/search", {"max_results": 1000}).get("experiments", [])
    shots = res / SHOTS
    if chromium:
        shots.mkdir(exist_ok=True)
        for old in shots.glob("*.png"):
            old.unlink()
    print(f"{'study':22s} {'cells on disk':>13s} {'finished runs':>13s}  study-run files")
    cells_of = {}
    for e in sorted(exps, key=lambda e: e["name"]):
        if e["name"] == "Default":
            continue
        study_dir = res / e["name"]
        on_disk = sum(1 for d in study_dir.glob("*") if d.is_dir() and any((d / f).exists() for f in CELL_FILES))
        cells = _search(base, e["experiment_id"], "tags.`lfd.role` = 'cell' and attributes.status = 'FINISHED'")
        cells_of[e["name"]] = cells
        parents = _search(base, e["experiment_id"], "tags.`lfd.role` = 'parent'")
        files = _artifacts(base, parents[0]["info"]["run_id"]) if parents else []
        tables = [f for f in files if f.endswith((".md", ".csv"))]
        flag = "" if on_disk == len(cells) else "   <-- differ"
        bad += bool(flag)
        print(f"{e['name']:22s} {on_disk:13d} {len(cells):13d}  {', '.join(tables) or '-'}{flag}")
        if chromium and cells and (not pages_of or e["name"] in pages_of):
            ok, msg = _page_check(chromium, base, e, cells, parents[0]["info"]["run_id"] if parents else None, shots)
            pages.append(f"  {e['name']:22s} {'page shows' if ok else 'PAGE LACKS'}: {msg}")
            bad += not ok
    print("store:")
    for name, ok, detail in _store_checks(base, res, exps, cells_of):
        print(f"  {'ok  ' if ok else 'FAIL'} {name}: {detail}")
        bad += not ok
    if chromium:
        ok, msg = _home_check(chromium, base, shots, exps)
        bad += not ok
        print("pages (as a person opens them):")
        print(f"  {'home':22s} {'page shows' if ok else 'PAGE LACKS'}: {msg}")
        print("\n".join(pages))
        print(
            f"screenshots: {shots}/home.png, <study>.png (cells view), <study>_table.png, <study>_cell.png; "
            f"browse: make mlflow-ui (prints {ui_url('http://127.0.0.1:5000')} and each study's links)"
        )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

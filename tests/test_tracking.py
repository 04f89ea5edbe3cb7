"""MLflow conventions of lfd.tracking on a throw-away sqlite store (no server, no browser)."""

from types import SimpleNamespace

import pytest

pytestmark = pytest.mark.workflow


def _store(tmp_path, studies=("a", "b")):
    from lfd import tracking

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    art = str(tmp_path / "mlartifacts")
    info = tracking.init_store(uri, art, {s: s for s in studies})
    return uri, art, info, SimpleNamespace(enabled=True, tracking_uri=uri, artifact_dir=art, git_rev="test")


def _client(uri):
    from mlflow import MlflowClient

    return MlflowClient(uri)


def _cell(t, study, cell, info, params=None, metrics=None):
    from lfd import tracking

    with tracking.cell_run(
        t, study, study, cell, params or {"seed": 0}, "h", parent_run_id=info[study]["parent_run_id"]
    ) as ml:
        ml.log_metrics(metrics or {"E_n": 1.5e-4})
        ml.log_text("x", "files/x.txt")
        return ml.active_run().info.run_id


def test_a_study_that_has_not_run_has_no_experiment_in_the_list(tmp_path):
    uri, _art, info, t = _store(tmp_path)
    client = _client(uri)
    assert [e.name for e in client.search_experiments()] == ["Default"]
    _cell(t, "a", "method=lr,seed=0", info)
    assert sorted(e.name for e in client.search_experiments()) == ["Default", "a"]
    parent = client.get_run(info["a"]["parent_run_id"])  # the id written upstream is the live study run
    assert parent.info.lifecycle_stage == "active" and parent.data.tags["lfd.role"] == "parent"


def test_init_store_again_keeps_the_ids_and_the_studies_that_ran(tmp_path):
    from lfd import tracking

    uri, art, info, t = _store(tmp_path)
    _cell(t, "a", "method=lr,seed=0", info)
    again = tracking.init_store(uri, art, {"a": "a", "b": "b"})
    assert again == info
    assert sorted(e.name for e in _client(uri).search_experiments()) == ["Default", "a"]


def test_a_rerun_deletes_the_replaced_run_and_its_artifacts_for_good(tmp_path):
    from mlflow.entities import ViewType

    uri, _art, info, t = _store(tmp_path, ("a",))
    first = _cell(t, "a", "method=lr,seed=0", info)
    run_dir = tmp_path / "mlartifacts" / "a" / first
    assert (run_dir / "artifacts/files/x.txt").exists()
    second = _cell(t, "a", "method=lr,seed=0", info)
    runs = _client(uri).search_runs(
        [info["a"]["experiment_id"]], "tags.`lfd.role` = 'cell'", run_view_type=ViewType.ALL
    )
    assert [r.info.run_id for r in runs] == [second]  # not even in the deleted stage
    assert not run_dir.exists()
    assert [p.name for p in (tmp_path / "mlartifacts" / "a").iterdir()] == [second]


def test_a_cell_run_carries_the_figures_of_its_directory_and_a_description_with_units(tmp_path):
    import matplotlib.pyplot as plt

    uri, _art, info, t = _store(tmp_path, ("a",))
    cell = tmp_path / "res/a/method=lr,seed=0"
    cell.mkdir(parents=True)
    fig = plt.figure()
    fig.savefig(cell / "before_after.png")
    plt.close(fig)
    rid = _cell(
        t,
        "a",
        cell.name,
        info,
        params={"seed": 0, "method.variant": "method=lr", "paths.cell_dir": str(cell)},
        metrics={"E_n": 1.5e-4, "tighten.tension_N": 3.0},
    )
    client = _client(uri)
    assert [f.path for f in client.list_artifacts(rid, "figures")] == ["figures/before_after.png"]
    note = client.get_run(rid).data.tags["mlflow.note.content"]
    assert note.startswith("Cell method=lr,seed=0 of the study a: method lr, scene default, seed 0.")
    assert "E_n in m^2" in note and "tighten.tension_N in N" in note and "figures/before_after.png" in note


def test_the_study_description_starts_with_plain_text_and_links_the_view_and_the_table(tmp_path):
    from lfd import tracking

    uri, _art, info, t = _store(tmp_path, ("a",))
    _cell(t, "a", "method=lr,seed=0", info, params={"seed": 0, "method.variant": "method=lr"})
    md = tmp_path / "table2.md"
    md.write_text("# 000 Table II: a\n\nTotal square error [m^2].\n\n| method | E_n |\n|---|---|\n| lr | 1.5e-4 |\n")
    client = _client(uri)
    client.log_artifact(info["a"]["parent_run_id"], str(md), "files")
    out = tracking.publish_study_page(uri, info["a"]["experiment_id"], "a", info["a"]["parent_run_id"])
    first, links = out["description"].split("\n\n")[:2]
    assert not set(first) & set("*`#[]|<>")
    assert first.startswith("000 Table II: a. 1 cells") and "E_n (m^2)" in first and "files/table2.md" in first
    exp_id, run_id = info["a"]["experiment_id"], info["a"]["parent_run_id"]
    assert tracking.study_page_url(exp_id) in links and tracking.study_table_url(exp_id, run_id, "table2.md") in links
    assert "| lr | 1.5e-4 |" in client.get_experiment(exp_id).tags["mlflow.note.content"]
    assert out["metrics"] == ["E_n"]


def test_urls_open_the_model_training_view():
    from lfd import tracking

    assert tracking.ui_url("http://h:1") == "http://h:1/#/experiments?workflowType=machine_learning"
    assert tracking.study_page_url("7").endswith("/runs?workflowType=machine_learning&viewStateShareKey=cells")
    assert (
        tracking.study_table_url("7", "r", "t.md")
        == "/#/experiments/7/runs/r/artifacts/files/t.md?workflowType=machine_learning"
    )


def test_study_urls_lists_only_studies_with_cells(tmp_path):
    from lfd.mlflow_server import study_urls

    uri, _art, info, t = _store(tmp_path)
    _cell(t, "b", "method=lr,seed=0", info)
    urls = study_urls(uri, "http://x")
    assert [u[0] for u in urls] == ["b"] and urls[0][1].startswith("http://x/#/experiments/") and urls[0][2] is None

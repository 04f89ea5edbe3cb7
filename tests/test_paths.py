"""One function names every cell (lfd.paths.cell_dir): the stages, the aggregates and the
Snakemake rules agree with the composed config's path templates."""

import re
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from lfd.config import CONF_DIR, register_configs
from lfd.paths import cell_dir, method_variant, path_for, scene_label, study_cell_dirs, template

REPO = Path(__file__).resolve().parents[1]


def _compose(*overrides):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_a_deformable_cell_is_the_one_the_execute_stage_writes():
    base = _compose("study=rope_sigma_sweep", "task=rope")
    cell = _compose(
        "study=rope_sigma_sweep",
        "task=rope",
        "method=ours",
        "method.params.sigma=0.3",
        "method.variant='method=ours,sigma=0.3'",
        "scene='length_m=1.60'",
        "seed=2",
    )
    d = cell_dir(base, scene="length_m=1.60", variant="method=ours,sigma=0.3", seed=2)
    assert (
        d
        == Path(cell.paths.scene_cell_dir)
        == Path("results/rope_sigma_sweep/length_m=1.6,method=ours,sigma=0.3,seed=2")
    )
    # a scene given as a mapping names the same cell
    assert cell_dir(base, scene={"length_m": 1.6}, variant="method=ours,sigma=0.3", seed=2) == d


def test_snakemake_wildcards_pass_through():
    base = _compose("study=towel_flatten", "task=towel")
    assert (
        cell_dir(base, scene="{scene}", variant="{variant}", seed="{seed}", as_template=True)
        == "results/towel_flatten/{scene},{variant},seed={seed}"
    )
    assert (
        template(
            base,
            "scene_cell_dir",
            scene="{scene}",
            seed="{seed}",
            **{"study.name": "{dstudy}", "method.variant": "{variant}"},
        )
        == "results/{dstudy}/{scene},{variant},seed={seed}"
    )
    assert (
        str(path_for(base, "warped_dir", scene=scene_label("width_m=0.76,height_m=0.45"), seed=1))
        == "results/warped/towel/width_m=0.76,height_m=0.45,seed=1"
    )


@pytest.mark.parametrize("medium", ["clay", "viscoelastic"])
def test_sculpting_cells_name_their_medium_as_the_stage_does(medium):
    base = _compose("task=sculpt", "study=sculpt_media")
    cell = _compose("task=sculpt", "study=sculpt_media", f"sim/medium={medium}", "method=gwdl", "seed=3")
    assert cell_dir(base, medium=medium, variant="method=gwdl,order=3", seed=3) == Path(cell.paths.cell_dir)
    cells = study_cell_dirs(base)
    assert len(cells) == len(base.study.media) * len(base.study.variants) * len(base.study.seeds)
    assert all(d.name.startswith(f"medium={m},{v},seed=") for m, v, _s, d in cells)


@pytest.mark.parametrize("overrides", [["method=lr"], ["method=gwdl"], ["method=lr", "sim/medium=viscoelastic"]])
def test_table1_aggregate_reads_the_cell_table1_writes(overrides):
    """The old copy ``method=<name>,seed=<n>`` missed a method's options (gwdl's order) and the medium."""
    method = overrides[0].split("=")[1]
    cell = _compose("study=sculpt_table1", *overrides, "seed=1")
    agg = _compose("study=sculpt_table1", *overrides[1:])
    assert cell_dir(agg, variant=method_variant(method, CONF_DIR), seed=1) == Path(cell.paths.cell_dir)
    assert method_variant(method, CONF_DIR) == cell.method.variant


def test_a_scene_is_refused_for_a_study_without_scenes():
    with pytest.raises(ValueError, match="not a deformable-object study"):
        cell_dir(_compose("study=sculpt_interp"), scene="length_m=1.6", variant="method=lr", seed=0)
    with pytest.raises(ValueError, match="unknown method 'foo'"):
        method_variant("foo", CONF_DIR)


def test_no_stage_or_rule_spells_a_cell_name_itself():
    """A cell's name (``...,<variant>,seed=<n>``) is built by lfd.paths only (log and benchmark
    file names of the rules are not cells)."""
    offenders = []
    files = [
        *(REPO / "lfd" / "stages").glob("*.py"),
        *(REPO / "lfd" / "experiments").glob("*.py"),
        *(REPO / "workflow" / "rules").glob("*.smk"),
        REPO / "Snakefile",
    ]
    for f in files:
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if re.search(r",seed=\{", line) and not re.search(r"/(logs|benchmarks)/", line):
                offenders.append(f"{f.relative_to(REPO)}:{i}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


@pytest.mark.parametrize(
    "overrides",
    [
        ("study=rope_sigma_sweep", "task=rope", "seed=3"),
        ("task=sculpt", "study=sculpt_media", "sim/medium=viscoelastic", "method=gwdl"),
        ("task=sculpt", "study=sculpt_interp", "method=lwpr", "results_dir=/tmp/elsewhere"),
        ("study=towel_flatten", "task=towel", "scene='width_m=0.76,height_m=0.45'"),
    ],
)
def test_template_resolves_as_the_whole_config_does(overrides):
    """template() resolves only the values a path refers to; it must give what resolving the
    whole (replaced) config gives, for every path and with replaced values."""
    from omegaconf import OmegaConf

    cfg = _compose(*overrides)
    replaced = {"seed": 7, "method.variant": "method=lr", "sim.medium.name": "coupled_clay"}
    for key in cfg.paths:
        for values in ({}, replaced):
            c = OmegaConf.to_container(cfg, resolve=False)
            for k, v in values.items():
                node = c
                *parents, leaf = k.split(".")
                for p in parents:
                    node = node.setdefault(p, {})
                node[leaf] = v
            assert template(cfg, key, **values) == str(OmegaConf.create(c).paths[key]), (key, values)

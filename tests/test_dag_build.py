"""The shortcuts of the Snakemake DAG build give what Hydra gives:

- workflow/lib/lfd_choices.py derives a job's config-group choices from the base config's
  instead of composing; here they are compared with Hydra's own composition, for the
  compositions the workflow names (every study's variants, tasks, media, budgets);
- workflow/lib/lfd_compose.py's cached and worker-composed configs equal an in-process
  composition;
- lfd.paths.template's shortcut for read-only configs resolves the same paths as a plain
  config.
"""

import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"
sys.path.insert(0, str(REPO / "workflow" / "lib"))

from lfd_choices import derived_choices  # noqa: E402

from lfd.config import register_configs  # noqa: E402
from lfd.paths import cell_dir, parse_variant, template  # noqa: E402

from lfd_compose import Composer, compose_container  # noqa: E402


def _hydra_choices(overrides):
    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3", job_name="test"):
        cfg = compose(config_name="config", overrides=list(overrides), return_hydra_config=True)
    return dict(OmegaConf.to_container(cfg.hydra.runtime.choices))


def _compositions(budget):
    """The extra overrides the workflow derives choices for (workflow/rules/common.smk:
    variant_choices, medium_cell_conf, study_exec_conf, MEDIUM_CHOICES), one variant per method."""
    out = []
    for f in sorted((CONF / "study").glob("*.yaml")):
        study = OmegaConf.load(f)
        seen = set()
        for v in study.get("variants") or []:
            ov = parse_variant(v)
            if ov[0] in seen and len(ov) == 1:
                continue
            seen.add(ov[0])
            if study.get("task"):
                out.append([f"study={f.stem}", f"task={study.task}", *ov])
            else:
                out.append(["task=sculpt", *ov, f"study={f.stem}"])
                out += [["task=sculpt", f"study={f.stem}", f"sim/medium={m}", *ov] for m in study.get("media") or []]
    out += [["task=sculpt", f"sim/medium={p.stem}"] for p in sorted((CONF / "sim" / "medium").glob("*.yaml"))]
    return [([f"budget={budget}"] if budget else [], extra) for extra in out]


@pytest.mark.parametrize("budget", [None, "ci"])
def test_derived_choices_are_hydras(budget):
    base_ov = [f"budget={budget}"] if budget else []
    base = _hydra_choices(base_ov)
    n_derived = 0
    for base_ov, extra in _compositions(budget):
        got = derived_choices(CONF, base, base_ov, extra)
        if got is None:
            continue
        n_derived += 1
        assert got == _hydra_choices([*base_ov, *extra]), extra
    # the shortcut is taken for the workflow's compositions (else the DAG composes them all)
    assert n_derived == len(_compositions(budget))


def test_choices_are_not_derived_where_a_group_option_selects_another():
    """``sim/sculpt.yaml`` selects a medium in its defaults list: changing ``sim`` is left to Hydra,
    as is every override form other than ``key=value``."""
    base = _hydra_choices([])
    sims = [p.stem for p in (CONF / "sim").glob("*.yaml")]
    for s in sims:
        d = OmegaConf.load(CONF / "sim" / f"{s}.yaml").get("defaults") or []
        if any(not isinstance(e, str) for e in d):
            assert derived_choices(CONF, base, [], [f"sim={s}"]) is None, s
    assert derived_choices(CONF, base, [], ["+foo=1"]) is None
    assert derived_choices(CONF, base, [], ["~method"]) is None
    assert derived_choices(CONF, base, [], ["nonexistent_key=1"]) is None


def test_cached_and_worker_composed_configs_equal_an_in_process_composition(tmp_path):
    """A config read back from the cache, or composed in a worker process, is the container of
    one in-process composition (``hydra`` reduced to its choices), read-only."""
    (tmp_path / "conf").symlink_to(CONF)
    (tmp_path / "lfd").symlink_to(REPO / "lfd")
    many = [["study=rope_tighten"], ["task=towel"], ["budget=ci", "study=sculpt_media"]]
    expected = [compose_container(str(CONF), ov) for ov in many]
    first = Composer(tmp_path)
    first.prefetch(many)  # worker processes
    for ov, want in zip(many, expected):
        cfg = first.get(ov)
        assert OmegaConf.is_readonly(cfg)
        assert OmegaConf.to_container(cfg, resolve=False) == want
    assert len(list(first.cache_dir.glob("*.pkl"))) == len(many)
    again = Composer(tmp_path)  # a second DAG build: from the cache
    for ov, want in zip(many, expected):
        assert OmegaConf.to_container(again.get(ov), resolve=False) == want


def test_templates_of_a_read_only_config_equal_those_of_a_plain_one():
    c = compose_container(str(CONF), ["study=rope_sigma_sweep", "task=rope"])
    plain = OmegaConf.create(c)
    ro = OmegaConf.create(c)
    OmegaConf.set_readonly(ro, True)
    cases = [
        dict(seed=s, scene=sc, **{"method.variant": v})
        for s in (0, 3, "{seed}")
        for sc in ("length_m=1.6", "{scene}")
        for v in ("method=ours,sigma=0.1", "{variant}")
    ]
    for values in cases:
        for key in ("scene_cell_dir", "demos_dir", "aligned"):
            assert template(ro, key, **values) == template(plain, key, **values), (key, values)
    for v in ("method=ours", "method=ours,sigma=3.0"):
        assert cell_dir(ro, variant=v, seed=1, scene="length_m=1.3") == cell_dir(
            plain, variant=v, seed=1, scene="length_m=1.3"
        )
    assert not OmegaConf.is_readonly(plain) and OmegaConf.to_container(ro, resolve=False) == c  # nothing was written

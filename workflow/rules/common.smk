# Helpers shared by all rule files, which compose the Hydra config once per study and
# derive every file name from the same templates the stages use (cfg.paths).
import shlex
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from lfd.config import register_configs

REPO = Path(workflow.current_basedir).resolve().parents[1]
CONF = REPO / "conf"
# Extra Hydra overrides for every stage, e.g. from the ci profile:
#   snakemake --config 'overrides=["budget=ci"]'
OVERRIDES = [str(o) for o in config.get("overrides", [])]


def hydra_compose(extra=()):
    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3", job_name="snakemake"):
        return compose(
            config_name="config",
            overrides=OVERRIDES + list(extra),
            return_hydra_config=True,
        )


BASE = hydra_compose()
RESULTS = str(BASE.results_dir)
# the budget may reproduce a subset (budget=ci: the fast studies)
STUDY_NAMES = list(BASE.budget.studies if BASE.budget.get("studies") is not None else BASE.studies)
STUDIES = {name: hydra_compose([f"study={name}"]) for name in STUDY_NAMES}


def conf_files(cfg, *groups):
    """YAML inputs of a job (config.yaml plus the chosen group files)."""
    choices = cfg.hydra.runtime.choices
    files = [CONF / "config.yaml"]
    for g in groups:
        files.append(CONF / g / f"{choices[g]}.yaml")
    budget = choices.get("budget")
    files.append(CONF / "budget" / f"{budget}.yaml")
    bt = CONF / "budget_task" / f"{choices['task']}_{budget}.yaml"
    if bt.exists():
        files.append(bt)
    return [str(f.relative_to(REPO)) for f in files]


def path_template(cfg, key, **wildcards):
    """Resolve cfg.paths.<key> with some values replaced by {wildcards}."""
    c = OmegaConf.to_container(cfg, resolve=False)
    c.pop("hydra", None)
    for k, v in wildcards.items():
        node = c
        *parents, leaf = k.split(".")
        for p in parents:
            node = node[p]
        node[leaf] = v
    return str(OmegaConf.create(c).paths[key])


def code_files(*patterns):
    """Source files of the lfd package a job reads (code edits rerun it)."""
    out = []
    for pat in patterns:
        out += sorted(str(p.relative_to(REPO)) for p in (REPO / "lfd").glob(pat))
    return out


def overrides(*items):
    """Quoted Hydra overrides for a shell command."""
    return " ".join(shlex.quote(o) for o in [*OVERRIDES, *items])


def study_targets():
    targets = []
    for name, cfg in STUDIES.items():
        targets += STUDY_TARGETS[name](cfg)
    return targets


# Each study file (workflow/rules/<stage>.smk) registers its final targets here.
STUDY_TARGETS = {}


def variant_overrides(variant):
    """Hydra overrides of a method variant (``method=gwdl,order=3``)."""
    from lfd.config import parse_variant

    return parse_variant(variant)


_VARIANT_CFG = {}


def variant_cfg(variant, study=None):
    """Composed config of one method variant (and study), cached."""
    key = (variant, study)
    if key not in _VARIANT_CFG:
        extra = ["task=sculpt", *variant_overrides(variant)] + ([f"study={study}"] if study else [])
        _VARIANT_CFG[key] = hydra_compose(extra)
    return _VARIANT_CFG[key]


def generalization_studies():
    return [n for n, c in STUDIES.items() if c.study.variants and not c.study.task]


# --- generalisation studies (used by sculpt.smk; GEN_CELL is defined there)

def fit_policy_conf(wildcards):
    return conf_files(variant_cfg(wildcards.variant), "method")


def generalize_conf(wildcards):
    return conf_files(variant_cfg(wildcards.variant, wildcards.study), "study", "method", "sim")


def fit_policy_overrides(wildcards):
    return overrides("task=sculpt", *variant_overrides(wildcards.variant), f"seed={wildcards.seed}")


def generalize_overrides(wildcards):
    return overrides("task=sculpt", f"study={wildcards.study}", *variant_overrides(wildcards.variant), f"seed={wildcards.seed}")


def study_cells(wildcards):
    cfg = STUDIES[wildcards.study]
    cell_errors = str(Path(GEN_CELL.replace("{study}", wildcards.study)) / "errors.csv")
    return expand(
        cell_errors,
        variant=cfg.study.variants,
        seed=cfg.study.seeds,
    )


def aggregate_overrides(wildcards):
    return overrides("task=sculpt", f"study={wildcards.study}")


def aggregate_conf(wildcards):
    return conf_files(STUDIES[wildcards.study], "study")

# Helpers shared by all rule files, which compose the Hydra config once per study and
# derive every file name from the same templates the stages use (cfg.paths).
import os
import shlex
from pathlib import Path
from types import SimpleNamespace

from lfd.paths import (aggregate_aligned_paths, cell_dir, method_variant, parse_scene, scene_label, scene_override,
                       study_cell_dirs, template)

REPO = Path(workflow.current_basedir).resolve().parents[1]
CONF = REPO / "conf"
# Extra Hydra overrides for every stage, e.g. from the ci profile:
#   snakemake --config 'overrides=["budget=ci"]'
OVERRIDES = [str(o) for o in config.get("overrides", [])]


# Composing one config takes 0.2 s of CPU and a DAG needs about twenty (one per study and task):
# workflow/lib/lfd_compose.py composes those missing from its cache (.snakemake/lfd-compose/,
# keyed by the overrides and a digest of conf/ and lfd/: any edit there starts a fresh cache) in
# parallel worker processes. Set LFD_COMPOSE_CACHE=0 to compose everything afresh.
from lfd_compose import Composer

COMPOSER = Composer(REPO, use_cache=os.environ.get("LFD_COMPOSE_CACHE", "1") != "0")


def hydra_compose(extra=()):
    """The composed config of OVERRIDES + extra (read-only; composed once per DAG)."""
    return COMPOSER.get([*OVERRIDES, *extra])


def prefetch_configs(extras):
    """Compose the configs of OVERRIDES + each of ``extras`` in parallel (then hydra_compose reads them)."""
    COMPOSER.prefetch([[*OVERRIDES, *e] for e in extras])


BASE = hydra_compose()
RESULTS = str(BASE.results_dir)
# the budget may reproduce a subset (budget=ci: the fast studies)
STUDY_NAMES = list(BASE.budget.studies if BASE.budget.get("studies") is not None else BASE.studies)
prefetch_configs([[f"study={name}"] for name in STUDY_NAMES] + [["task=sculpt"]])
STUDIES = {name: hydra_compose([f"study={name}"]) for name in STUDY_NAMES}


# Most jobs' YAML inputs differ from a composed config's by a method, study or medium override
# only: their group choices are derived from the base config's (workflow/lib/lfd_choices.py),
# not composed (0.2 s each). LFD_COMPOSE_ALL=1 composes every one of them instead.
_CHOICES = {}


def group_choices(extra):
    """Hydra's group choices (``hydra.runtime.choices``) of the composition of OVERRIDES + extra."""
    from lfd_choices import derived_choices

    key = tuple(OVERRIDES) + tuple(extra)
    if COMPOSER.composed(key):
        return hydra_compose(extra).hydra.runtime.choices
    if key not in _CHOICES:
        ch = None
        if os.environ.get("LFD_COMPOSE_ALL", "0") != "1":
            ch = derived_choices(CONF, BASE.hydra.runtime.choices, OVERRIDES, list(extra))
        _CHOICES[key] = ch if ch is not None else hydra_compose(extra).hydra.runtime.choices
    return _CHOICES[key]


def conf_files(cfg, *groups):
    """YAML inputs of a job (config.yaml plus the chosen group files) of a composed config."""
    return choice_files(cfg.hydra.runtime.choices, *groups)


def choice_files(choices, *groups):
    """YAML inputs of a job (config.yaml plus the chosen group files) from its group choices."""
    files = [CONF / "config.yaml"]
    for g in groups:
        files.append(CONF / g / f"{choices[g]}.yaml")
    budget = choices.get("budget")
    files.append(CONF / "budget" / f"{budget}.yaml")
    bt = CONF / "budget_task" / f"{choices['task']}_{budget}.yaml"
    if bt.exists():
        files.append(bt)
    return [str(f.relative_to(REPO)) for f in files]


_TEMPLATES = {}


def path_template(cfg, key, **wildcards):
    """Resolve cfg.paths.<key> with some values replaced by {wildcards} (lfd.paths.template: the stages' resolver)."""
    k = (id(cfg), key, tuple(sorted((n, type(v).__name__, str(v)) for n, v in wildcards.items())))
    hit = _TEMPLATES.get(k)
    if hit is None or hit[0] is not cfg:  # (a composed config is read-only and lives as long as the DAG)
        hit = _TEMPLATES[k] = (cfg, template(cfg, key, **wildcards))
    return hit[1]


# every task of conf/task/: a job of one task does not depend on another task's world module
TASK_NAMES = tuple(sorted(p.stem for p in (CONF / "task").glob("*.yaml")))
_STAGE_CODE = {}


def stage_code(kind, task=None):
    """Source files of the lfd package a job of ``kind`` imports (its stage function's import
    closure, workflow/lib/lfd_code.py: JOBS names the kinds), so editing one reruns the job."""
    from lfd_code import job_code

    key = (kind, None if task is None else str(task))
    if key not in _STAGE_CODE:
        _STAGE_CODE[key] = job_code(kind, REPO, task=key[1], tasks=TASK_NAMES)
    return _STAGE_CODE[key]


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
    from lfd.paths import parse_variant

    return parse_variant(variant)


def variant_choices(variant, study=None):
    """Group choices of one sculpting method variant (and study)."""
    return group_choices(["task=sculpt", *variant_overrides(variant)] + ([f"study={study}"] if study else []))


def studies_of_kind(*kinds):
    """The studies of this run whose study.kind is one of ``kinds`` (lfd.config.StudyKind; the
    one dispatch table is lfd.config.STUDY_KINDS)."""
    return [n for n, c in STUDIES.items() if str(c.study.kind) in kinds]


def generalization_studies():
    return studies_of_kind("generalize", "media")


# --- generalisation studies (used by sculpt.smk; GEN_CELL is defined there)

def fit_policy_conf(wildcards):
    return choice_files(variant_choices(wildcards.variant), "method")


def generalize_conf(wildcards):
    return choice_files(variant_choices(wildcards.variant, wildcards.study), "study", "method", "sim", "sim/medium")


def fit_policy_overrides(wildcards):
    return overrides("task=sculpt", *variant_overrides(wildcards.variant), f"seed={wildcards.seed}")


def generalize_overrides(wildcards):
    return overrides("task=sculpt", f"study={wildcards.study}", *variant_overrides(wildcards.variant), f"seed={wildcards.seed}")


def aggregate_overrides(wildcards):
    return overrides("task=sculpt", f"study={wildcards.study}")


def aggregate_conf(wildcards):
    return conf_files(STUDIES[wildcards.study], "study")


# --- studies over media (used by sculpt.smk; MEDIUM_CHOICES is defined there)
def medium_overrides(wc, *items):
    return overrides("task=sculpt", f"sim/medium={wc.medium}", *items)


def medium_cell_conf(wc):
    choices = group_choices(["task=sculpt", f"study={wc.study}", f"sim/medium={wc.medium}", *variant_overrides(wc.variant)])
    return choice_files(choices, "study", "method", "sim", "sim/medium")


# --- the aggregate of a generalisation study: its inputs are named by the same path
# functions the job uses (lfd.paths), so the DAG tracks what it reads
def aggregate_cells(wc):
    return [str(d / "errors.csv") for _m, _v, _s, d in study_cell_dirs(STUDIES[wc.study])]


def aggregate_aligned(wc):
    """The aligned demos of the study's first seed (per medium), which the aggregate plots."""
    return aggregate_aligned_paths(STUDIES[wc.study])


# --- deformable-object studies (used by deformable.smk)
DEF_STUDIES = studies_of_kind("deformable")
DEF_TASKS = sorted({str(STUDIES[n].study.task) for n in DEF_STUDIES})
prefetch_configs([[f"task={t}"] for t in DEF_TASKS])
TASK_CFG = {t: hydra_compose([f"task={t}"]) for t in DEF_TASKS}


# voxel size of the clouds given to TPS-RPM: a study setting, shared by every study of a task
WARP_VOXEL = {
    t: [f"study.voxel_m={v}" for v in sorted({STUDIES[n].study.voxel_m for n in DEF_STUDIES if STUDIES[n].study.task == t} - {None})[:1]]
    for t in DEF_TASKS
}


def task_stages(task):
    from lfd.tasks import get_task  # the task's spec: plain data, no simulator

    return list(get_task(task).stages)


def def_demos_dir(task):
    return path_template(TASK_CFG[task], "demos_dir", seed="{seed}")


_DEF_WARPED = {}


def def_warped(task):
    if task not in _DEF_WARPED:
        _DEF_WARPED[task] = _def_warped(task)
    return _DEF_WARPED[task]


def _def_warped(task):
    return os.path.join(path_template(TASK_CFG[task], "warped_dir", seed="{seed}", scene="{scene}"), "{stage}.npz")


def study_stages(study):
    cfg = STUDIES[study]
    return list(cfg.study.stages) or task_stages(str(cfg.study.task))


def variant_cells(variants):
    """Per-cell overrides of method variants (``method=gwdl,order=3`` -> its group and parameter overrides)."""
    return [list(variant_overrides(v)) for v in variants]


def union_of(lists):
    """The items of several lists, first occurrence order, without repeats."""
    out = []
    for xs in lists:
        out += [x for x in xs if x not in out]
    return out


def cell_args(cells):
    """``--cell "<overrides>"`` arguments of ``python -m lfd batch``: a cell's overrides as typed
    after the shell (``scene='length_m=1.6'``), space-separated, double-quoted for the shell."""
    out = []
    for cell in cells:
        if any(" " in o for o in cell):
            raise ValueError(f"an override of a batched cell contains a space: {cell}")
        inner = " ".join(cell)
        out.append("--cell " + (f'"{inner}"' if not any(ch in inner for ch in '"$`\\!') else shlex.quote(inner)))
    return " ".join(out)


def study_scenes(study):
    """Scene labels of a deformable study (the cells' and warped files' names)."""
    return [scene_label(parse_scene(sc)) for sc in STUDIES[study].study.scenes]


def task_warps(task):
    """(scene label, stage) of every warped file the task's studies read, in study order."""
    out = []
    for n in DEF_STUDIES:
        if str(STUDIES[n].study.task) == task:
            out += [(sc, st) for sc in study_scenes(n) for st in study_stages(n) if (sc, st) not in out]
    return out


def study_exec_entries(study):
    """(scene label, variant, per-cell overrides) of a deformable study's executions, in the
    order of its cells (seed, study and task are common to them)."""
    entries = []
    for sc in study_scenes(study):
        for v in STUDIES[study].study.variants:
            ov = variant_overrides(v)
            # method.variant names the cell (a sweep variant such as method=ours,sigma=0.3 is not the group file's)
            name = [f"method.variant='{v}'"] if len(ov) > 1 else []
            entries.append((sc, v, [*ov, *name, scene_override(sc)]))
    return entries


def study_exec_cells(study):
    """Per-cell overrides of a deformable study's executions, in :func:`study_exec_entries` order."""
    return [cell for _sc, _v, cell in study_exec_entries(study)]


# --- identical cells computed once. A cell of two studies with the same identity (lfd.config.
# cell_identity: the config less the study's name, lists and paper numbers) computes the same
# numbers and files: it is computed once, by the execute_shared_<task> job, into
# results/cells/<task>/<scene>,<variant>,seed=<s>,id=<digest>, and every study that has it copies
# it (share_from=..., which checks the identity) and logs its own MLflow run. A cell is shared
# when the studies that have it list the same seeds (so one job per seed holds it).
_STUDY_ID = {}


def _study_cell_id(study):
    if study not in _STUDY_ID:
        from lfd.config import cell_identity

        _STUDY_ID[study] = cell_identity(STUDIES[study])
    return _STUDY_ID[study]


def _shared_cells():
    """{task: {key: dict(dir=template, cell=overrides, studies=[...], seeds=[...])}} of the cells
    two or more studies of this run have (same identity and the same seeds)."""
    import hashlib

    if str(config.get("share_cells", True)).lower() in ("0", "false", "no"):
        return {}  # snakemake --config share_cells=0: every study computes every cell (to compare)
    by_key = {}
    for s in DEF_STUDIES:
        for sc, v, cell in study_exec_entries(s):
            key = (str(STUDIES[s].study.task), _study_cell_id(s), tuple(variant_overrides(v)), sc)
            by_key.setdefault(key, []).append((s, v, cell))
    out = {}
    for key, holders in by_key.items():
        studies = [s for s, _, _ in holders]
        seeds = {tuple(STUDIES[s].study.seeds) for s in studies}
        if len(studies) < 2 or len(seeds) != 1:
            continue
        task, _, _, sc = key
        first, v, cell = holders[0]
        digest = hashlib.sha1(repr(key).encode()).hexdigest()[:8]
        out.setdefault(task, {})[key] = dict(
            dir=path_template(TASK_CFG[task], "shared_cell_dir", seed="{seed}", scene=sc,
                              **{"method.variant": v, "cell_id": digest}), cell=[f"study={first}", *cell],
            studies=studies, variants={s: v2 for s, v2, _ in holders}, seeds=list(next(iter(seeds))), scene=sc)
    return out




_SHARED = {}


def shared_cells():
    """:func:`_shared_cells`, computed once per DAG."""
    if "all" not in _SHARED:
        _SHARED["all"] = _shared_cells()
    return _SHARED["all"]


def shared_of(study):
    """{(scene label, variant): shared cell dir template} of a study's cells computed once."""
    return {(key[3], sh["variants"][study]): sh["dir"] for cells in shared_cells().values() for key, sh in cells.items()
            if study in sh["variants"]}


def shared_groups(task):
    """The seeds lists of the task's shared cells, one execute_shared job per list: [(seeds, [cells])]."""
    groups = {}
    for sh in shared_cells().get(task, {}).values():
        groups.setdefault(tuple(sh["seeds"]), []).append(sh)
    return list(groups.items())


def study_exec_plan(study, seed):
    """Per-cell overrides of a study's execution job at one seed: its own cells, and the shared
    ones with share_from= the directory they are copied from."""
    shared = shared_of(study)
    out = []
    for sc, v, cell in study_exec_entries(study):
        d = shared.get((sc, v))
        out.append([*cell, f"share_from='{d.format(seed=seed)}'"] if d else cell)
    return out


def study_shared_inputs(study, seed):
    """The shared cells' files a study's execution job copies (its inputs)."""
    return [f"{d.format(seed=seed)}/{f}" for d in shared_of(study).values() for f in ("results.csv", "plan.npz", "metrics.json")]


_EXEC_DIRS = {}
_EXEC_DIRS = {}


def study_exec_dirs(study):
    """Cell directories of a study's executions, with a {seed} wildcard, in study_exec_entries order."""
    if study not in _EXEC_DIRS:
        cfg = STUDIES[study]
        _EXEC_DIRS[study] = [cell_dir(cfg, scene=sc, variant=v, seed="{seed}", as_template=True)
                             for sc in study_scenes(study) for v in cfg.study.variants]
    return list(_EXEC_DIRS[study])


def study_exec_conf(study):
    """YAML inputs of a study's executions: every variant's study, task and method files."""
    cfg = STUDIES[study]
    files = []
    for v in cfg.study.variants:
        for f in choice_files(group_choices([f"study={study}", f"task={cfg.study.task}", *variant_overrides(v)]), "study", "task", "method"):
            if f not in files:
                files.append(f)
    return files


def deformable_cells(wc):
    """The results of every cell of a study: its executions' outputs (study_exec_dirs) per seed."""
    cfg = STUDIES[wc.dstudy]
    dirs = study_exec_dirs(wc.dstudy)  # scene-major, then variant, as below
    return [f"{d.format(seed=s)}/results.csv" for d in dirs for s in cfg.study.seeds]


def deformable_warped(wc):
    cfg = STUDIES[wc.dstudy]
    task = str(cfg.study.task)
    sc = scene_label(parse_scene(cfg.study.scenes[-1]))
    return [def_warped(task).format(scene=sc, seed=cfg.study.seeds[0], stage=study_stages(wc.dstudy)[0])]



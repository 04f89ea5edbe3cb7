# Deformable-object studies of paper 001 (rope, pipe, towel, whiteboard):
#   synth (task x stage x seed) -> warp (task x scene x seed x stage) -> execute
#   (study x scene x method variant x seed) -> aggregate (study).
from lfd.config import scene_override

DEF_STUDIES = [n for n, c in STUDIES.items() if c.study.task]
DEF_TASKS = sorted({str(STUDIES[n].study.task) for n in DEF_STUDIES})
TASK_CFG = {t: hydra_compose([f"task={t}"]) for t in DEF_TASKS}
SIM_CODE = code_files("sim/deformable.py", "sim/world.py", "sim/robot.py", "sim/pybullet_util.py", "sim/errors.py", "data.py")
TASK_CODE = {
    "rope": code_files("sim/rope.py"),
    "pipe": code_files("sim/rope.py", "sim/pipe.py"),
    "towel": code_files("sim/towel.py"),
    "whiteboard": code_files("sim/whiteboard.py"),
}
LEARN_CODE = code_files("registration/*.py", "align/*.py", "warped_demos.py", "impedance.py", "experiments/deformable.py", "stages/deformable.py")


wildcard_constraints:
    scene=r"default|[a-z_]+=[0-9.]+(,[a-z_]+=[0-9.]+)*",
    dstudy="|".join(DEF_STUDIES) or "no-such-study",


# voxel size of the clouds given to TPS-RPM: a study setting, shared by every study of a task
WARP_VOXEL = {
    t: [f"study.voxel_m={v}" for v in sorted({STUDIES[n].study.voxel_m for n in DEF_STUDIES if STUDIES[n].study.task == t} - {None})[:1]]
    for t in DEF_TASKS
}


def task_stages(task):
    from lfd.sim.deformable import STAGES

    return list(STAGES[task])


def def_demos_dir(task):
    return path_template(TASK_CFG[task], "demos_dir", seed="{seed}")


def def_warped(task):
    return path_template(TASK_CFG[task], "warped_dir", seed="{seed}", scene="{scene}") + "/{stage}.npz"


def study_stages(study):
    cfg = STUDIES[study]
    return list(cfg.study.stages) or task_stages(str(cfg.study.task))


for _task in DEF_TASKS:

    rule:
        name:
            f"synth_{_task}"
        input:
            conf=conf_files(TASK_CFG[_task], "task"),
            code=SIM_CODE + TASK_CODE[_task] + code_files("stages/deformable.py"),
        output:
            demos=[f"{def_demos_dir(_task)}/{{stage}}/demo_{k}.npz" for k in range(TASK_CFG[_task].task.n_demos)],
            fig=f"{def_demos_dir(_task)}/{{stage}}/demos.png",
        wildcard_constraints:
            stage="|".join(task_stages(_task)),
        conda:
            "../envs/lfd.yaml"
        log:
            f"{RESULTS}/logs/synth/{_task}/{{stage}},seed={{seed}}.log",
        benchmark:
            f"{RESULTS}/benchmarks/synth/{_task}/{{stage}},seed={{seed}}.tsv"
        params:
            ov=lambda wc, t=_task: overrides(f"task={t}", f"task.stage={wc.stage}", f"seed={wc.seed}"),
        threads: 1
        resources:
            mem_mb=2000,
            runtime=30,
        shell:
            "python -m lfd synth {params.ov} > {log} 2>&1"

    rule:
        name:
            f"warp_{_task}"
        input:
            demos=[f"{def_demos_dir(_task)}/{{stage}}/demo_{k}.npz" for k in range(TASK_CFG[_task].task.n_demos)],
            conf=conf_files(TASK_CFG[_task], "task"),
            code=SIM_CODE + TASK_CODE[_task] + LEARN_CODE,
        output:
            warped=def_warped(_task),
        wildcard_constraints:
            stage="|".join(task_stages(_task)),
        conda:
            "../envs/lfd.yaml"
        log:
            f"{RESULTS}/logs/warp/{_task}/{{scene}},seed={{seed}}/{{stage}}.log",
        benchmark:
            f"{RESULTS}/benchmarks/warp/{_task}/{{scene}},seed={{seed}}/{{stage}}.tsv"
        params:
            ov=lambda wc, t=_task: overrides(f"task={t}", f"task.stage={wc.stage}", scene_override(wc.scene), f"seed={wc.seed}", *WARP_VOXEL[t]),
        threads: 1
        resources:
            mem_mb=3000,
            runtime=30,
        shell:
            "python -m lfd warp {params.ov} > {log} 2>&1"


def execute_inputs(wc):
    task = str(STUDIES[wc.dstudy].study.task)
    return [def_warped(task).format(scene=wc.scene, seed=wc.seed, stage=s) for s in study_stages(wc.dstudy)]


def execute_conf(wc):
    cfg = STUDIES[wc.dstudy]
    return conf_files(hydra_compose([f"study={wc.dstudy}", f"task={cfg.study.task}", *variant_overrides(wc.variant)]), "study", "task", "method")


def execute_overrides(wc):
    cfg = STUDIES[wc.dstudy]
    return overrides(f"study={wc.dstudy}", f"task={cfg.study.task}", *variant_overrides(wc.variant), scene_override(wc.scene), f"seed={wc.seed}")


DEF_CELL = f"{RESULTS}/{{dstudy}}/{{scene}},{{variant}},seed={{seed}}"


rule execute_cell:
    input:
        warped=execute_inputs,
        init=ancient(rules.tracking_init.output),
        conf=execute_conf,
        code=SIM_CODE + LEARN_CODE + code_files("sim/rope.py", "sim/pipe.py", "sim/towel.py", "sim/whiteboard.py"),
    output:
        results=f"{DEF_CELL}/results.csv",
        plan=f"{DEF_CELL}/plan.npz",
        metrics=f"{DEF_CELL}/metrics.json",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/{{dstudy}}/{{scene}},{{variant}},seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/{{dstudy}}/{{scene}},{{variant}},seed={{seed}}.tsv"
    params:
        ov=execute_overrides,
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    shell:
        "python -m lfd execute {params.ov} > {log} 2>&1"


def deformable_cells(wc):
    from lfd.config import parse_scene, scene_label

    cfg = STUDIES[wc.dstudy]
    return [
        f"{RESULTS}/{wc.dstudy}/{scene_label(parse_scene(sc))},{v},seed={s}/results.csv"
        for sc in cfg.study.scenes
        for v in cfg.study.variants
        for s in cfg.study.seeds
    ]


def deformable_warped(wc):
    from lfd.config import parse_scene, scene_label

    cfg = STUDIES[wc.dstudy]
    task = str(cfg.study.task)
    sc = scene_label(parse_scene(cfg.study.scenes[-1]))
    return [def_warped(task).format(scene=sc, seed=cfg.study.seeds[0], stage=study_stages(wc.dstudy)[0])]


rule aggregate_deformable:
    input:
        cells=deformable_cells,
        warped=deformable_warped,
        conf=lambda wc: conf_files(STUDIES[wc.dstudy], "study") + [str(p.relative_to(REPO)) for p in [CONF / "claims" / f"{wc.dstudy}.yaml"] if p.exists()],
    output:
        summary=report(f"{RESULTS}/{{dstudy}}/summary.csv", caption="../report/deformable_table.rst", category="Deformable objects (paper 001)", subcategory="{dstudy}"),
        figure=report(f"{RESULTS}/{{dstudy}}/figure.png", caption="../report/deformable_figure.rst", category="Deformable objects (paper 001)", subcategory="{dstudy}"),
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/{{dstudy}}/aggregate.log",
    benchmark:
        f"{RESULTS}/benchmarks/{{dstudy}}/aggregate.tsv"
    params:
        ov=lambda wc: overrides(f"study={wc.dstudy}", f"task={STUDIES[wc.dstudy].study.task}"),
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "python -m lfd aggregate {params.ov} > {log} 2>&1"


for _name in DEF_STUDIES:
    STUDY_TARGETS[_name] = lambda cfg: [f"{RESULTS}/{cfg.study.name}/summary.csv"]

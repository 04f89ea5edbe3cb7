# Deformable-object studies of paper 001 (rope, pipe, towel, whiteboard):
#   synth (task x stage x seed) -> warp (task x scene x seed x stage) -> execute
#   (study x scene x method variant x seed) -> aggregate (study).
# Helpers (DEF_STUDIES, TASK_CFG, def_warped, ...) are in common.smk.


wildcard_constraints:
    scene=r"default|[a-z_]+=[0-9.]+(,[a-z_]+=[0-9.]+)*",
    dstudy="|".join(DEF_STUDIES) or "no-such-study",


for _task in DEF_TASKS:

    rule:
        name:
            f"synth_{_task}"
        input:
            conf=conf_files(TASK_CFG[_task], "task"),
            code=stage_code("synth-deformable", _task),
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

    # warps: one job per (task, seed), every scene and stage the task's studies use, in one
    # process (python -m lfd batch warp): the work of a warp is seconds, its start-up 2-3 s
    rule:
        name:
            f"warp_{_task}"
        input:
            demos=[f"{def_demos_dir(_task)}/{st}/demo_{k}.npz" for st in task_stages(_task) for k in range(TASK_CFG[_task].task.n_demos)],
            conf=conf_files(TASK_CFG[_task], "task"),
            code=stage_code("warp", _task),
        output:
            warped=[def_warped(_task).format(scene=sc, stage=st, seed="{seed}") for sc, st in task_warps(_task)],
        conda:
            "../envs/lfd.yaml"
        log:
            f"{RESULTS}/logs/warp/{_task}/seed={{seed}}.log",
        benchmark:
            f"{RESULTS}/benchmarks/warp/{_task}/seed={{seed}}.tsv"
        params:
            common=lambda wc, t=_task: overrides(f"task={t}", f"seed={wc.seed}", *WARP_VOXEL[t]),
            cells=lambda wc, t=_task: cell_args([[f"task.stage={st}", scene_override(sc)] for sc, st in task_warps(t)]),
        threads: 1
        resources:
            mem_mb=3000,
            runtime=lambda wc, t=_task: 10 + 2 * len(task_warps(t)),
        shell:
            "python -m lfd batch warp {params.common} {params.cells} > {log} 2>&1"


# cells two or more studies have (the same identity, common.smk): computed once per (task,
# seed), without MLflow tracking; each study's execution job copies them and logs its own run
for _task in DEF_TASKS:
    for _k, (_seeds, _cells) in enumerate(shared_groups(_task)):
        _name = f"{_task}_{_k}" if _k else _task

        rule:
            name:
                f"execute_shared_{_name}"
            input:
                warped=sorted({def_warped(_task).format(scene=c["scene"], stage=st, seed="{seed}")
                               for c in _cells for st in study_stages(c["studies"][0])}),
                conf=sorted({f for c in _cells for f in study_exec_conf(c["studies"][0])}),
                code=stage_code("execute", _task),
            output:
                results=[f"{c['dir']}/results.csv" for c in _cells],
                plan=[f"{c['dir']}/plan.npz" for c in _cells],
                metrics=[f"{c['dir']}/metrics.json" for c in _cells],
            wildcard_constraints:
                seed="|".join(str(x) for x in _seeds),
            conda:
                "../envs/lfd.yaml"
            log:
                f"{RESULTS}/logs/cells/{_name}/seed={{seed}}.log",
            benchmark:
                f"{RESULTS}/benchmarks/cells/{_name}/seed={{seed}}.tsv"
            params:
                common=lambda wc, t=_task: overrides(f"task={t}", f"seed={wc.seed}", "tracking=off"),
                cells=lambda wc, cs=_cells: cell_args([[*c["cell"], f"paths.scene_cell_dir='{c['dir'].format(seed=wc.seed)}'"]
                                                       for c in cs]),
            threads: 1
            resources:
                mem_mb=3000,
                runtime=lambda wc, cs=_cells: 10 + 2 * len(cs),
            shell:
                "python -m lfd batch execute {params.common} {params.cells} > {log} 2>&1"


# executions: one job per (study, seed), every scene and method variant of the study, in one
# process (python -m lfd batch execute; each cell composes its own config as a single
# `python -m lfd execute` would). A failing cell fails its job after the other cells ran.
for _study in DEF_STUDIES:
    _task = str(STUDIES[_study].study.task)

    rule:
        name:
            f"execute_{_study}"
        input:
            warped=[def_warped(_task).format(scene=sc, stage=st, seed="{seed}") for sc in study_scenes(_study) for st in study_stages(_study)],
            shared=lambda wc, s=_study: study_shared_inputs(s, wc.seed),
            init=ancient(rules.tracking_init.output),
            conf=study_exec_conf(_study),
            code=stage_code("execute", _task),
        output:
            results=[f"{d}/results.csv" for d in study_exec_dirs(_study)],
            plan=[f"{d}/plan.npz" for d in study_exec_dirs(_study)],
            metrics=[f"{d}/metrics.json" for d in study_exec_dirs(_study)],
        conda:
            "../envs/lfd.yaml"
        log:
            f"{RESULTS}/logs/{_study}/seed={{seed}}.log",
        benchmark:
            f"{RESULTS}/benchmarks/{_study}/seed={{seed}}.tsv"
        params:
            common=lambda wc, s=_study, t=_task: overrides(f"study={s}", f"task={t}", f"seed={wc.seed}"),
            cells=lambda wc, s=_study: cell_args(study_exec_plan(s, wc.seed)),
        threads: 1
        resources:
            mem_mb=3000,
            runtime=lambda wc, s=_study: 10 + 2 * len(study_exec_cells(s)),
        shell:
            "python -m lfd batch execute {params.common} {params.cells} > {log} 2>&1"


rule aggregate_deformable:
    input:
        cells=deformable_cells,
        warped=deformable_warped,
        conf=lambda wc: conf_files(STUDIES[wc.dstudy], "study") + [str(p.relative_to(REPO)) for p in [CONF / "claims" / f"{wc.dstudy}.yaml"] if p.exists()],
        code=lambda wc: stage_code("aggregate-deformable", STUDIES[wc.dstudy].study.task),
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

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


rule execute_cell:
    input:
        warped=execute_inputs,
        init=ancient(rules.tracking_init.output),
        conf=execute_conf,
        code=lambda wc: SIM_CODE + LEARN_CODE + TASK_CODE[str(STUDIES[wc.dstudy].study.task)],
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


rule aggregate_deformable:
    input:
        cells=deformable_cells,
        warped=deformable_warped,
        conf=lambda wc: conf_files(STUDIES[wc.dstudy], "study") + [str(p.relative_to(REPO)) for p in [CONF / "claims" / f"{wc.dstudy}.yaml"] if p.exists()],
        code=REPORT_CODE,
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

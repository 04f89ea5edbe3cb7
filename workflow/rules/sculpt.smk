# Sculpting studies of paper 000. Table I: python -m lfd table1 study=sculpt_table1 method=lr seed=<seed>

T1 = STUDIES.get("sculpt_table1") or hydra_compose(["study=sculpt_table1"])
T1_CELL = path_template(T1, "cell_dir", seed="{seed}", **{"method.name": "{method}"})
T1_DIR = path_template(T1, "study_dir")


rule table1_cell:
    input:
        aligned=rules.align_sculpt.output.aligned,
        init=rules.tracking_init.output,
        conf=conf_files(T1, "study", "method"),
        code=code_files("policies/*.py", "experiments/sculpt.py", "stages/sculpt.py"),
    output:
        table=f"{T1_CELL}/table1.csv",
        md=f"{T1_CELL}/table1.md",
        fig=f"{T1_CELL}/fig3.png",
        metrics=f"{T1_CELL}/metrics.json",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/sculpt_table1/method={{method}},seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/sculpt_table1/method={{method}},seed={{seed}}.tsv"
    params:
        ov=lambda wc: overrides("task=sculpt", "study=sculpt_table1", f"method={wc.method}", f"seed={wc.seed}"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "python -m lfd table1 {params.ov} > {log} 2>&1"


rule table1_aggregate:
    input:
        cells=expand(f"{T1_CELL}/table1.csv", seed=T1.study.seeds, method=T1.study.methods),
        conf=conf_files(T1, "study"),
    output:
        table=f"{T1_DIR}/table1.csv",
        md=f"{T1_DIR}/table1.md",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/sculpt_table1/aggregate.log",
    benchmark:
        f"{RESULTS}/benchmarks/sculpt_table1/aggregate.tsv"
    params:
        ov=overrides("task=sculpt", "study=sculpt_table1"),
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "python -m lfd aggregate {params.ov} > {log} 2>&1"


STUDY_TARGETS["sculpt_table1"] = lambda cfg: [f"{T1_DIR}/table1.csv", f"{T1_DIR}/table1.md"]

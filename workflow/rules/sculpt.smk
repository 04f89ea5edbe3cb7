# Sculpting studies of paper 000. Table I: python -m lfd table1 study=sculpt_table1 method=lr seed=<seed>

T1 = STUDIES.get("sculpt_table1") or hydra_compose(["study=sculpt_table1"])
T1_CELL = path_template(T1, "cell_dir", seed="{seed}", **{"method.variant": "method={method}"})
T1_DIR = path_template(T1, "study_dir")


rule table1_cell:
    input:
        aligned=rules.align_sculpt.output.aligned,
        init=ancient(rules.tracking_init.output),  # experiment ids only: a new study must not rerun cells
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
        table=report(f"{T1_DIR}/table1.csv", caption="../report/table1.rst", category="Sculpting (paper 000)", subcategory="sculpt_table1"),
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


# Generalisation studies (Tables II-III, Fig. 6, the sweep): one fitted policy
# per (method variant, seed), shared by every study; one cell per (study, variant, seed).
GEN_STUDIES = generalization_studies()
GEN_VARIANTS = sorted({v for n in GEN_STUDIES for v in STUDIES[n].study.variants})
POLICY_DIR = path_template(SCULPT, "policy_dir", seed="{seed}", **{"method.variant": "{variant}"})
GEN_CELL = path_template(SCULPT, "cell_dir", seed="{seed}", **{"method.variant": "{variant}", "study.name": "{study}"})


wildcard_constraints:
    seed=r"\d+",
    variant=r"method=[^/]+",
    study="|".join(GEN_STUDIES) or "no-such-study",


rule fit_policy:
    input:
        aligned=rules.align_sculpt.output.aligned,
        conf=fit_policy_conf,
        code=code_files("policies/*.py", "experiments/sculpt*.py", "stages/sculpt_generalize.py"),
    output:
        policy=f"{POLICY_DIR}/policy.pkl",
        chosen=f"{POLICY_DIR}/chosen.json",
        cv=f"{POLICY_DIR}/cv.csv",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/fit_policy/{{variant}},seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/fit_policy/{{variant}},seed={{seed}}.tsv"
    params:
        ov=fit_policy_overrides,
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    shell:
        "python -m lfd fit-policy {params.ov} > {log} 2>&1"


rule generalize_cell:
    input:
        policy=rules.fit_policy.output.policy,
        demos=rules.synth_sculpt.output.demos,
        init=ancient(rules.tracking_init.output),  # experiment ids only: a new study must not rerun cells
        conf=generalize_conf,
        code=code_files("sim/sculpt.py", "experiments/sculpt_generalize.py", "stages/sculpt_generalize.py"),
    output:
        errors=f"{GEN_CELL}/errors.csv",
        executions=f"{GEN_CELL}/executions.npz",
        metrics=f"{GEN_CELL}/metrics.json",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/{{study}}/{{variant}},seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/{{study}}/{{variant}},seed={{seed}}.tsv"
    params:
        ov=generalize_overrides,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        "python -m lfd generalize {params.ov} > {log} 2>&1"


rule generalize_aggregate:
    input:
        cells=study_cells,
        aligned=expand(rules.align_sculpt.output.aligned, seed=0),
        conf=aggregate_conf,
    output:
        summary=report(
            f"{RESULTS}/{{study}}/summary.csv",
            caption="../report/generalize_table.rst",
            category="Sculpting (paper 000)",
            subcategory="{study}",
        ),
        figure=report(
            f"{RESULTS}/{{study}}/figure.png",
            caption="../report/generalize_figure.rst",
            category="Sculpting (paper 000)",
            subcategory="{study}",
        ),
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/{{study}}/aggregate.log",
    benchmark:
        f"{RESULTS}/benchmarks/{{study}}/aggregate.tsv"
    params:
        ov=aggregate_overrides,
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "python -m lfd aggregate {params.ov} > {log} 2>&1"


for _name in GEN_STUDIES:
    STUDY_TARGETS[_name] = lambda cfg: [f"{RESULTS}/{cfg.study.name}/summary.csv"]

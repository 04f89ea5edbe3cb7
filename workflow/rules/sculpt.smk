# Sculpting studies of paper 000. Table I: python -m lfd table1 study=sculpt_table1 method=lr seed=<seed>

T1 = STUDIES[studies_of_kind("table1")[0]] if studies_of_kind("table1") else hydra_compose(["study=sculpt_table1"])
T1_NAME = str(T1.study.name)
T1_CELL = path_template(T1, "cell_dir", seed="{seed}", **{"method.variant": "{variant}"})
T1_DIR = path_template(T1, "study_dir")
# the cells of the study's methods, named as the stages name them (lfd.paths)
T1_CELLS = [cell_dir(T1, variant=method_variant(m, CONF), seed=s, as_template=True) for s in T1.study.seeds for m in T1.study.methods]


rule table1_cell:
    input:
        aligned=rules.align_sculpt.output.aligned,
        init=ancient(rules.tracking_init.output),  # experiment ids only: a new study must not rerun cells
        conf=conf_files(T1, "study", "method"),
        code=stage_code("table1", "sculpt"),
    output:
        table=f"{T1_CELL}/table1.csv",
        md=f"{T1_CELL}/table1.md",
        fig=f"{T1_CELL}/fig3.png",
        metrics=f"{T1_CELL}/metrics.json",
    wildcard_constraints:
        variant=r"method=[^/]+",
        seed=r"\d+",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/{T1_NAME}/{{variant}},seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/{T1_NAME}/{{variant}},seed={{seed}}.tsv"
    params:
        ov=lambda wc: overrides("task=sculpt", f"study={T1_NAME}", *variant_overrides(wc.variant), f"seed={wc.seed}"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "python -m lfd table1 {params.ov} > {log} 2>&1"


rule table1_aggregate:
    input:
        cells=[f"{d}/table1.csv" for d in T1_CELLS],
        conf=conf_files(T1, "study"),
        code=stage_code("aggregate-table1", "sculpt"),
    output:
        table=report(f"{T1_DIR}/table1.csv", caption="../report/table1.rst", category="Sculpting (paper 000)", subcategory=T1_NAME),
        md=f"{T1_DIR}/table1.md",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/{T1_NAME}/aggregate.log",
    benchmark:
        f"{RESULTS}/benchmarks/{T1_NAME}/aggregate.tsv"
    params:
        ov=overrides("task=sculpt", f"study={T1_NAME}"),
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "python -m lfd aggregate {params.ov} > {log} 2>&1"


STUDY_TARGETS[T1_NAME] = lambda cfg: [f"{T1_DIR}/table1.csv", f"{T1_DIR}/table1.md"]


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


# One job per seed (and medium) fits every variant, one per (study, seed) executes them, each
# in one process (python -m lfd batch ...): a fit or an execution is seconds of work, its
# start-up 2-3 s. The per-variant command of a cell is the batch's overrides plus the --cell's.
GEN_CODE = stage_code("generalize", "sculpt")
FIT_CODE = stage_code("fit-policy", "sculpt")


rule fit_policy:
    input:
        aligned=rules.align_sculpt.output.aligned,
        conf=union_of(choice_files(variant_choices(v), "method") for v in GEN_VARIANTS),
        code=FIT_CODE,
    output:
        policy=[f"{POLICY_DIR.format(variant=v, seed='{seed}')}/policy.pkl" for v in GEN_VARIANTS],
        chosen=[f"{POLICY_DIR.format(variant=v, seed='{seed}')}/chosen.json" for v in GEN_VARIANTS],
        cv=[f"{POLICY_DIR.format(variant=v, seed='{seed}')}/cv.csv" for v in GEN_VARIANTS],
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/fit_policy/seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/fit_policy/seed={{seed}}.tsv"
    params:
        common=lambda wc: overrides("task=sculpt", f"seed={wc.seed}"),
        cells=cell_args(variant_cells(GEN_VARIANTS)),
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    shell:
        "python -m lfd batch fit-policy {params.common} {params.cells} > {log} 2>&1"


# studies over media (study.media) have their own rules below
MEDIA_STUDIES = [n for n in GEN_STUDIES if str(STUDIES[n].study.kind) == "media"]
PLAIN_GEN_STUDIES = [n for n in GEN_STUDIES if n not in MEDIA_STUDIES]


for _study in PLAIN_GEN_STUDIES:
    _vs = list(STUDIES[_study].study.variants)

    rule:
        name:
            f"generalize_{_study}"
        input:
            policy=[f"{POLICY_DIR.format(variant=v, seed='{seed}')}/policy.pkl" for v in _vs],
            demos=rules.synth_sculpt.output.demos,
            aligned=rules.align_sculpt.output.aligned,
            init=ancient(rules.tracking_init.output),  # experiment ids only: a new study must not rerun cells
            conf=union_of(choice_files(variant_choices(v, _study), "study", "method", "sim", "sim/medium") for v in _vs),
            code=GEN_CODE,
        output:
            errors=[f"{GEN_CELL.format(study=_study, variant=v, seed='{seed}')}/errors.csv" for v in _vs],
            executions=[f"{GEN_CELL.format(study=_study, variant=v, seed='{seed}')}/executions.npz" for v in _vs],
            train_mse=[f"{GEN_CELL.format(study=_study, variant=v, seed='{seed}')}/train_mse.csv" for v in _vs],
            metrics=[f"{GEN_CELL.format(study=_study, variant=v, seed='{seed}')}/metrics.json" for v in _vs],
        conda:
            "../envs/lfd.yaml"
        log:
            f"{RESULTS}/logs/{_study}/seed={{seed}}.log",
        benchmark:
            f"{RESULTS}/benchmarks/{_study}/seed={{seed}}.tsv"
        params:
            common=lambda wc, s=_study: overrides("task=sculpt", f"study={s}", f"seed={wc.seed}"),
            cells=cell_args(variant_cells(_vs)),
        threads: 1
        resources:
            mem_mb=2000,
            runtime=30,
        shell:
            "python -m lfd batch generalize {params.common} {params.cells} > {log} 2>&1"


# --- studies over media (study.media, e.g. sculpt_media): synth -> align -> fit-policy ->
# generalize in each medium of conf/sim/medium/. The default medium's files are the rules'
# above (shared with the other studies); another medium's lie under medium=<name>
# (lfd.paths.medium_dir). The cells of a study over media are named medium=<name>,<variant>.
MEDIA = sorted({str(m) for n in MEDIA_STUDIES for m in STUDIES[n].study.media})
MEDIUM_CHOICES = {m: group_choices(["task=sculpt", f"sim/medium={m}"]) for m in MEDIA}
_MW = {"sim.medium.name": "{medium}"}
M_DEMOS = path_template(SCULPT, "demos_dir", seed="{seed}", **_MW)
M_ALIGNED = path_template(SCULPT, "aligned", seed="{seed}", **_MW)
M_POLICY_DIR = path_template(SCULPT, "policy_dir", seed="{seed}", **{"method.variant": "{variant}"}, **_MW)
M_GEN_CELL = path_template(SCULPT, "cell_dir", seed="{seed}", **{"method.variant": "{variant}", "study.name": "{study}"}, **_MW)
# per medium (the default one resolves to the shared paths above)
DEMOS_OF = {m: path_template(SCULPT, "demos_dir", seed="{seed}", **{"sim.medium.name": m}) for m in MEDIA}
ALIGNED_OF = {m: path_template(SCULPT, "aligned", seed="{seed}", **{"sim.medium.name": m}) for m in MEDIA}
POLICY_OF = {m: path_template(SCULPT, "policy_dir", seed="{seed}", **{"method.variant": "{variant}", "sim.medium.name": m}) for m in MEDIA}
N_SCULPT_DEMOS = len(SCULPT.task.depths_m)


wildcard_constraints:
    medium="|".join(MEDIA) or "no-such-medium",


use rule synth_sculpt as synth_sculpt_medium with:
    input:
        conf=lambda wc: choice_files(MEDIUM_CHOICES[wc.medium], "task", "sim", "sim/medium"),
        code=stage_code("synth-sculpt", "sculpt"),
    output:
        demos=[f"{M_DEMOS}/demo_{k + 1}.npz" for k in range(N_SCULPT_DEMOS)],
        fig=f"{M_DEMOS}/demos.png",
    log:
        f"{RESULTS}/logs/synth/sculpt/medium={{medium}}/seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/synth/sculpt/medium={{medium}}/seed={{seed}}.tsv"
    params:
        ov=lambda wc: medium_overrides(wc, f"seed={wc.seed}"),


use rule align_sculpt as align_sculpt_medium with:
    input:
        demos=rules.synth_sculpt_medium.output.demos,
        conf=conf_files(SCULPT, "align"),
        code=stage_code("align", "sculpt"),
    output:
        aligned=M_ALIGNED,
        fig=str(Path(M_ALIGNED).with_name("aligned.png")),
    log:
        f"{RESULTS}/logs/align/sculpt/medium={{medium}}/seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/align/sculpt/medium={{medium}}/seed={{seed}}.tsv"
    params:
        ov=lambda wc: medium_overrides(wc, f"seed={wc.seed}"),


rule fit_policy_medium:
    input:
        aligned=rules.align_sculpt_medium.output.aligned,
        conf=union_of(choice_files(variant_choices(v), "method") for v in GEN_VARIANTS),
        code=FIT_CODE,
    output:
        policy=[f"{M_POLICY_DIR.format(variant=v, seed='{seed}', medium='{medium}')}/policy.pkl" for v in GEN_VARIANTS],
        chosen=[f"{M_POLICY_DIR.format(variant=v, seed='{seed}', medium='{medium}')}/chosen.json" for v in GEN_VARIANTS],
        cv=[f"{M_POLICY_DIR.format(variant=v, seed='{seed}', medium='{medium}')}/cv.csv" for v in GEN_VARIANTS],
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/fit_policy/medium={{medium}}/seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/fit_policy/medium={{medium}}/seed={{seed}}.tsv"
    params:
        common=lambda wc: medium_overrides(wc, f"seed={wc.seed}"),
        cells=cell_args(variant_cells(GEN_VARIANTS)),
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    shell:
        "python -m lfd batch fit-policy {params.common} {params.cells} > {log} 2>&1"


for _study in MEDIA_STUDIES:
    _vs = list(STUDIES[_study].study.variants)

    rule:
        name:
            f"generalize_{_study}"
        input:
            policy=lambda wc, vs=_vs: [f"{POLICY_OF[wc.medium].format(variant=v, seed=wc.seed)}/policy.pkl" for v in vs],
            demos=lambda wc: [f"{DEMOS_OF[wc.medium].format(seed=wc.seed)}/demo_{k + 1}.npz" for k in range(N_SCULPT_DEMOS)],
            aligned=lambda wc: ALIGNED_OF[wc.medium].format(seed=wc.seed),
            init=ancient(rules.tracking_init.output),  # experiment ids only: a new study must not rerun cells
            conf=lambda wc, s=_study, vs=_vs: union_of(medium_cell_conf(SimpleNamespace(study=s, medium=wc.medium, variant=v)) for v in vs),
            code=GEN_CODE,
        output:
            errors=[f"{M_GEN_CELL.format(study=_study, variant=v, seed='{seed}', medium='{medium}')}/errors.csv" for v in _vs],
            executions=[f"{M_GEN_CELL.format(study=_study, variant=v, seed='{seed}', medium='{medium}')}/executions.npz" for v in _vs],
            train_mse=[f"{M_GEN_CELL.format(study=_study, variant=v, seed='{seed}', medium='{medium}')}/train_mse.csv" for v in _vs],
            metrics=[f"{M_GEN_CELL.format(study=_study, variant=v, seed='{seed}', medium='{medium}')}/metrics.json" for v in _vs],
        conda:
            "../envs/lfd.yaml"
        log:
            f"{RESULTS}/logs/{_study}/medium={{medium}},seed={{seed}}.log",
        benchmark:
            f"{RESULTS}/benchmarks/{_study}/medium={{medium}},seed={{seed}}.tsv"
        params:
            common=lambda wc, s=_study: medium_overrides(wc, f"study={s}", f"seed={wc.seed}"),
            cells=cell_args(variant_cells(_vs)),
        threads: 1
        resources:
            mem_mb=2000,
            runtime=30,
        shell:
            "python -m lfd batch generalize {params.common} {params.cells} > {log} 2>&1"


# the aggregate of a generalisation study: its inputs are named by the same path functions the
# job uses (lfd.paths; aggregate_cells, aggregate_aligned in common.smk), so the DAG tracks what it reads
rule generalize_aggregate:
    input:
        cells=aggregate_cells,
        aligned=aggregate_aligned,
        conf=aggregate_conf,
        claims="conf/claims/sculpt.yaml",
        code=stage_code("aggregate-generalize", "sculpt"),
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
    wildcard_constraints:
        study="|".join(PLAIN_GEN_STUDIES) or "no-such-study",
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


use rule generalize_aggregate as media_aggregate with:
    output:
        summary=report(
            f"{RESULTS}/{{study}}/summary.csv",
            caption="../report/generalize_table.rst",
            category="Sculpting (paper 000)",
            subcategory="{study}",
        ),
        figure=report(
            f"{RESULTS}/{{study}}/figure.png",
            caption="../report/media_figure.rst",
            category="Sculpting (paper 000)",
            subcategory="{study}",
        ),
        claims=report(
            f"{RESULTS}/{{study}}/claims.csv",
            caption="../report/media_claims.rst",
            category="Sculpting (paper 000)",
            subcategory="{study}",
        ),
    wildcard_constraints:
        study="|".join(MEDIA_STUDIES) or "no-such-study",


for _name in PLAIN_GEN_STUDIES:
    STUDY_TARGETS[_name] = lambda cfg: [f"{RESULTS}/{cfg.study.name}/summary.csv"]
for _name in MEDIA_STUDIES:
    STUDY_TARGETS[_name] = lambda cfg: [f"{RESULTS}/{cfg.study.name}/claims.csv", f"{RESULTS}/{cfg.study.name}/summary.csv"]

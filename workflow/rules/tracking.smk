# The MLflow store, experiments and parent runs are created once, upstream of
# every job that logs, so parallel first writers never race on the schema.
#
# The job depends on the study -> experiment names (a param), not on the study files: an edited
# study file must not rerun it. When it reruns, Snakemake 9 skips the mtime check of the jobs
# below it that read its output as ancient() (as in snakemake/snakemake#4166), so the cells of an
# edited study would wait for a second `snakemake`. For the same reason it has no code= input:
# an edit of lfd/ that reruns the cells (their code inputs, common.smk: stage_code) must not rerun it.

from lfd.stages.tracking_init import study_experiments


localrules:
    tracking_init,


rule tracking_init:
    input:
        conf=conf_files(BASE, "tracking"),
    output:
        path_template(BASE, "tracking_init"),
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/tracking_init.log",
    benchmark:
        f"{RESULTS}/benchmarks/tracking_init.tsv"
    params:
        ov=overrides(),
        experiments=",".join(f"{s}:{e}" for s, e in study_experiments().items()),
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "python -m lfd init-tracking {params.ov} > {log} 2>&1"

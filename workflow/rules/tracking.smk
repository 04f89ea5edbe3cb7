# The MLflow store, experiments and parent runs are created once, upstream of
# every job that logs, so parallel first writers never race on the schema.


localrules:
    tracking_init,


rule tracking_init:
    input:
        conf=conf_files(BASE, "tracking") + sorted(str(p.relative_to(REPO)) for p in (CONF / "study").glob("*.yaml")),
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
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "python -m lfd init-tracking {params.ov} > {log} 2>&1"

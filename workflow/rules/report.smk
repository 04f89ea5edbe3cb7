# results/REPORT.md from every study's generated tables (python -m lfd report).


localrules:
    report_md,


rule report_md:
    input:
        study_targets(),
        code=stage_code("report"),
    output:
        f"{RESULTS}/REPORT.md",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/report.log",
    benchmark:
        f"{RESULTS}/benchmarks/report.tsv"
    params:
        ov=overrides(),
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "python -m lfd report {params.ov} > {log} 2>&1"

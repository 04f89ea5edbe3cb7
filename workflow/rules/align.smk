# Multidimensional DTW of the demos of one seed: python -m lfd align seed=<seed>

SCULPT_ALIGNED = path_template(SCULPT, "aligned", seed="{seed}")


rule align_sculpt:
    input:
        demos=rules.synth_sculpt.output.demos,
        conf=conf_files(SCULPT, "align"),
        code=stage_code("align", "sculpt"),
    output:
        aligned=SCULPT_ALIGNED,
        fig=str(Path(SCULPT_ALIGNED).with_name("aligned.png")),
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/align/sculpt/seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/align/sculpt/seed={{seed}}.tsv"
    params:
        ov=lambda wc: overrides("task=sculpt", f"seed={wc.seed}"),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    shell:
        "python -m lfd align {params.ov} > {log} 2>&1"

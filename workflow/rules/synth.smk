# Demonstration synthesis: python -m lfd synth task=<task> seed=<seed>

SCULPT = hydra_compose(["task=sculpt"])
SCULPT_DEMOS = path_template(SCULPT, "demos_dir", seed="{seed}")


rule synth_sculpt:
    input:
        conf=conf_files(SCULPT, "task", "sim", "sim/medium"),
        code=stage_code("synth-sculpt", "sculpt"),
    output:
        demos=[f"{SCULPT_DEMOS}/demo_{k + 1}.npz" for k in range(len(SCULPT.task.depths_m))],
        fig=f"{SCULPT_DEMOS}/demos.png",
    conda:
        "../envs/lfd.yaml"
    log:
        f"{RESULTS}/logs/synth/sculpt/seed={{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/synth/sculpt/seed={{seed}}.tsv"
    params:
        ov=lambda wc: overrides("task=sculpt", f"seed={wc.seed}"),
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "python -m lfd synth {params.ov} > {log} 2>&1"

# One job per experiment x seed. The job has no input files on purpose: a run folder
# that holds metrics.csv and run.json (for example committed from GPU runs) is done, and
# no change of code or file dates makes Snakemake retrain it (see docs/pipeline.md,
# "Committed results"). Delete the folder, or pass --forcerun train, to retrain.


rule train:
    output:
        metrics="results/{scale}/runs/{experiment}/seed{seed}/metrics.csv",
        run="results/{scale}/runs/{experiment}/seed{seed}/run.json",
    log:
        "logs/{scale}/train/{experiment}/seed{seed}.log",
    conda:
        "../envs/repro.yaml"
    params:
        out=lambda wc: runs.run_dir(wc.scale, wc.experiment, wc.seed),
        # One persistent XLA compilation cache per scale, shared by its jobs.
        cache=lambda wc: f".jax_cache/{wc.scale}",
    resources:
        # --resources gpu=1 keeps one training job per GPU; on SLURM it is --gpus=1.
        gpu=1,
        runtime=lambda wc: get_scale(wc.scale).runtime_minutes,
        mem_mb=lambda wc: get_scale(wc.scale).mem_mb,
    shell:
        "export REPRO_JAX_CACHE={params.cache} JAX_COMPILATION_CACHE_DIR={params.cache}; "
        "python -m repro train --experiment {wildcards.experiment} --seed {wildcards.seed} "
        "--scale {wildcards.scale} --out {params.out} > {log} 2>&1"

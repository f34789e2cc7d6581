# One job per experiment x seed. The job has no input files on purpose: a run folder
# that repro.runs calls done (run.json says complete, names this folder's run, and its
# metrics.csv reached the scale's budget; committed from GPU runs, say) is never retrained
# because of a change of code or file dates (see docs/pipeline.md, "Committed results").
# An unfinished run leaves no metrics.csv/run.json in its folder (it is staged under
# .staging/ until published), so Snakemake plans its job, and `repro train` resumes it
# from its checkpoint. `repro train` refuses a folder holding a complete run or a
# checkpoint of another config, and a folder another process is writing.
# Included only with train=true: train=false never trains, whatever the options.


rule train:
    output:
        metrics=f"{RUN}/{contracts.METRICS}",
        run=f"{RUN}/{contracts.MANIFEST}",
    log:
        "logs/{scale}/train/{experiment}/seed{seed}.log",
    conda:
        "../envs/repro.yaml"
    params:
        out=lambda wc: contracts.run_dir(wc.scale, wc.experiment, wc.seed),
        # One persistent XLA compilation cache per scale, shared by its jobs.
        cache=lambda wc: f".jax_cache/{wc.scale}",
    resources:
        # On SLURM gpu=1 is --gpus=1. On one machine, `--resources gpu_slots=<GPUs x K>` with
        # REPRO_SLOTS_PER_GPU=K runs K jobs per card: repro.gpu pins each to a device
        # (CUDA_VISIBLE_DEVICES) without JAX's 75% preallocation (docs/gpu.md).
        gpu=1,
        gpu_slots=1,
        runtime=lambda wc: get_scale(wc.scale).runtime_minutes,
        mem_mb=lambda wc: get_scale(wc.scale).mem_mb,
    shell:
        "export REPRO_JAX_CACHE={params.cache} JAX_COMPILATION_CACHE_DIR={params.cache}; "
        "python -m repro.gpu -- python -m repro train --experiment {wildcards.experiment} --seed {wildcards.seed} "
        "--scale {wildcards.scale} --out {params.out} > {log} 2>&1"


# A run folder whose metrics.csv and run.json are present but that is not done (written in
# place and cut short, or short of the scale's budget): the same command finishes it in
# place; its output is only a stamp (removed once the figures that wanted it are built).
rule resume:
    output:
        temp("logs/{scale}/resume/{experiment}/seed{seed}.resumed"),
    log:
        "logs/{scale}/train/{experiment}/seed{seed}.resume.log",
    conda:
        "../envs/repro.yaml"
    params:
        out=lambda wc: contracts.run_dir(wc.scale, wc.experiment, wc.seed),
        cache=lambda wc: f".jax_cache/{wc.scale}",
    resources:
        gpu=1,
        gpu_slots=1,
        runtime=lambda wc: get_scale(wc.scale).runtime_minutes,
        mem_mb=lambda wc: get_scale(wc.scale).mem_mb,
    shell:
        "export REPRO_JAX_CACHE={params.cache} JAX_COMPILATION_CACHE_DIR={params.cache}; "
        "python -m repro.gpu -- python -m repro train --experiment {wildcards.experiment} --seed {wildcards.seed} "
        "--scale {wildcards.scale} --out {params.out} > {log} 2>&1 && touch {output}"

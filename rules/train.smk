# One job per experiment x seed, whose only output is a stamp outside the run folder
# (logs/<scale>/train/<experiment>/seed<k>.trained): Snakemake deletes a job's outputs
# before it forces the job (--forcerun), when the job fails and when it reruns an
# incomplete one (--rerun-incomplete after a killed controller), so no file of a run
# folder is ever one of them. The run folder belongs to `repro train`: it refuses a
# complete run, resumes an incomplete one from its checkpoint, and publishes the new
# files only once they are whole (repro.runs.folder); a complete run stays until its replacement
# is published, whatever Snakemake is asked.
#
# The job has no input files on purpose: a run folder that repro.runs.done_rule calls done (run.json
# says complete, names this folder's run, and its metrics.csv reached the scale's budget;
# committed from GPU runs, say) is read as it is and never planned, so neither a change of
# code nor file dates make Snakemake retrain it (docs/pipeline.md, "Committed results"). To
# retrain a complete run: `python -m repro train ... --force`.
# Included only with train=true: train=false never trains, whatever the options.


rule train:
    output:
        temp(TRAIN_STAMP),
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
        # REPRO_SLOTS_PER_GPU=K runs K jobs per card: repro.gpu.slots pins each to a device
        # (CUDA_VISIBLE_DEVICES) without JAX's 75% preallocation (docs/gpu.md).
        gpu=1,
        gpu_slots=1,
        runtime=lambda wc: get_scale(wc.scale).runtime_minutes,
        mem_mb=lambda wc: get_scale(wc.scale).mem_mb,
    shell:
        "export REPRO_JAX_CACHE={params.cache} JAX_COMPILATION_CACHE_DIR={params.cache}; "
        "python -m repro.gpu.slots -- python -m repro train --experiment {wildcards.experiment} --seed {wildcards.seed} "
        "--scale {wildcards.scale} --out {params.out} > {log} 2>&1 && touch {output}"

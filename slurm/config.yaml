# The SLURM profile: `snakemake --profile slurm` (typed from the repository root, where
# Snakemake finds this folder) submits every training job with sbatch; aggregation,
# plots, checks and the provenance table are local rules and run where snakemake runs.
#
# Keep your cluster's settings out of this file: pass them on the command line, e.g.
#   snakemake --profile slurm --default-resources slurm_partition=gpu slurm_account=myproj
# or put them in a profile of your own next to this one (see docs/pipeline.md). At start-up
# (a dry run `snakemake --profile slurm -n` too) the pipeline prints the partition and
# account the training jobs go to, and whether `sbatch` is on PATH
# (repro.pipeline.cluster, called from rules/report.smk).
#
# What each training job asks for:
#   one GPU     the train rule's resource gpu=1, which the plugin turns into
#               `sbatch --gpus=1` (set gpu_model, or gres, under set-resources to
#               request a model or `--gres=gpu:...` instead)
#   runtime     repro.registry.experiments.SCALES[scale].runtime_minutes (`sbatch -t`)
#   memory      repro.registry.experiments.SCALES[scale].mem_mb (`sbatch --mem`)
#   CPUs        set-threads below (`sbatch --cpus-per-task`)

executor: slurm
jobs: 100
latency-wait: 60
printshellcmds: true
# A failed run does not stop the others; a rerun starts only what is missing.
keep-going: true
# A preempted or killed job is started again, and training resumes from its checkpoint.
rerun-incomplete: true
# Retrain only missing runs, never because code or file dates changed (see
# docs/pipeline.md, "Committed results").
rerun-triggers: [mtime, params]

# Preempted jobs go back into the queue (`sbatch --requeue`).
slurm-requeue: true
# How the plugin polls job states. Left at its default: `sacct` where SLURM accounting
# is available, else `squeue` (which needs MinJobAge long enough that finished jobs are
# still listed). Set `slurm-status-command: squeue` on clusters without accounting.
# slurm-status-command: squeue
# slurm-logdir: .snakemake/slurm_logs

set-resources:
  train:
    gpu: 1
    # gpu_model: a100
    # slurm_partition: gpu
    # slurm_account: myproject
    # slurm_extra: "'--constraint=...'"

set-threads:
  train: 8

default-resources:
  # slurm_partition: <your partition>
  # slurm_account: <your account>
  runtime: 30
  mem_mb: 4000

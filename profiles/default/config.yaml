# Snakemake's workflow profile, read by every `snakemake` typed in this folder (beside
# --profile slurm, whose settings agree). A step reruns when one of its inputs is newer
# than its outputs (mtime) or the list of run folders it reads changed (params: a seed or
# an experiment added or removed), never because the same runs are now named by their own
# files rather than by their train job's stamp: that "input set" trigger would redo every
# figure after the run that trained its runs (rules/common.smk, run_inputs).
rerun-triggers: [mtime, params]

# The test's layer on top of the shipped profile (slurm/config.yaml), which stays the user's:
#
#   snakemake --profile slurm --profile tests/slurm/profile ...
#
# Snakemake reads both; a key set here replaces the shipped one, so this layer sets only
# what the one-node test cluster of tests/slurm/start.sh needs and never a resource list
# (`default-resources` or `set-resources` here would replace the shipped lists wholesale,
# GPU request included). The partition comes from the cluster's default partition ("ci")
# and, explicitly, from SBATCH_PARTITION in tests/test_slurm.py.

# The test cluster runs no accounting daemon: sacct never reports, squeue does (the
# cluster keeps finished jobs visible for MinJobAge=600 s).
slurm-status-command: squeue

# Poll often: the smoke jobs take seconds, not hours.
slurm-init-seconds-before-status-checks: 2
seconds-between-status-checks: 2

# The test checks that every training job went through sbatch by its SLURM log; the
# plugin deletes the logs of successful jobs unless told to keep them.
slurm-keep-successful-logs: true

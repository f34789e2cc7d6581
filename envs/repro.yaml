# Conda environment for cluster users: Python, the package's pinned dependencies and the
# package itself (editable, from the repository root).
#
#   cd <repository root>           # ${PWD} below must be the repository root
#   conda env create -f envs/repro.yaml && conda activate repro
#   snakemake --profile slurm
#
# Every rule also names this file (conda:), so `snakemake --sdm conda ...` started from
# the repository root builds it once under .snakemake/conda/ instead.
# jax[cuda12] brings the CUDA 12 wheels for NVIDIA GPUs (Linux x86_64); on a CPU-only
# machine JAX falls back to the CPU. The version ranges are pyproject.toml's.
name: repro
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - pip:
      - "jax[cuda12]>=0.10.2,<0.12"
      - -e ${PWD}

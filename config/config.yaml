# The pipeline's knobs. Override any of them on the command line, e.g.
#   snakemake figures/fig6.pdf --cores 2 --config scale=smoke seeds=3
# config/schema.yaml checks every value before a job starts.

# Budget of every training run (repro.registry.experiments.SCALES):
#   cpu3   the paper's 3-cube task on a CPU (native MuJoCo, 2 x 256 towers, 2.56M decisions,
#          5 seeds), committed: Figures 1, 3, 4, 6 and 7 at 3 cubes (the default)
#   smoke  seconds per run on a CPU; proves the pipeline, not the science (2 seeds)
#   gpu    a few minutes per run on one H100, 5e6 steps = 2.5% of the paper's (2 seeds)
#   paper  the paper's protocol: 2e8 steps, 3 seeds (10 for StableCRL-Scaled)
#   cpu    native MuJoCo and 2 x 256 towers on a CPU, 3 seeds: the one-cube controls
#          (cpu_controls) and the paper's trends at 2 cubes (cpu_trends), in about an hour
# Results live in results/<scale>/; figures/<scale>/<figure>.pdf names the scale in its
# footer, and figures/figN.pdf is the configured scale's figure for the paper's Figure N
# (at cpu3, figures/fig6.pdf is cpu3_fig6: Figure 6 at 3 cubes).
scale: cpu3

# Seeds per experiment. null: the scale's own count (above). An integer n trains
# seeds 0 .. n-1 of every experiment; raising it adds only the new seeds' jobs.
seeds: null

# Figures that `snakemake` (no target) builds. null: the scale's own (smoke, gpu and
# paper: fig1-fig8 and ext_reset, beyond the paper, first-state against fresh
# auto-resets; cpu: cpu_controls and cpu_trends), or a list, e.g. [fig6, fig3].
# fig2 (throughput) is drawn from results/bench/sps.csv, which `python -m repro bench`
# writes on a GPU; while that file is missing, fig2 is left out of the default target
# (with a notice) and `snakemake figures/fig2.pdf` fails with a message saying so.
figures: null

# true: train every missing run. false: never train; build figures, claims and the
# report from the run folders present under results/<scale>/runs/ and list the
# missing runs (at start-up and in the report's provenance table); a figure with no
# complete run is left out of the default target, and asked for by name it is an error.
# null: the scale's own default: false for the scales whose runs are committed (cpu3,
# cpu, gpu), true for smoke and paper.
train: null

# true: run paper_checks on the figure CSVs and show its verdicts in the report.
check: true

$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  Configuration of the StableCRL pipeline (config/config.yaml). Keys not listed here
  (propertyNames) are refused, so that a misspelt key does not silently fall back to its
  default; every key is required and none is filled in (the Snakefile validates with
  set_default=False), so a config file that lacks one is refused naming it.
type: object
propertyNames:
  enum: [scale, seeds, figures, train, check]
properties:
# The scale, seeds and figures entries are generated from the registry:
# `python -m repro.docgen.config_schema --write config/schema.yaml` (a test checks them).
# registry:begin
  scale:
    description: Budget of every training run (repro.registry.experiments.SCALES).
    type: string
    enum: [smoke, gpu, paper, cpu, cpu3]
  seeds:
    description: Seeds per experiment; null means the scale's own count.
    type: ["integer", "null"]
    minimum: 1
    maximum: 1000  # repro.pipeline.run_plan.MAX_SEEDS
  figures:
    description: Figures built by the default target; null means the scale's own.
    type: ["array", "null"]
    items:
      type: string
      enum: [fig1, fig2, fig3, fig4, fig5, fig6, fig7, fig8, ext_reset, cpu_controls, gpu_controls, cpu_trends, cpu3_fig1, cpu3_fig7, cpu3_fig6, cpu3_fig3, cpu3_fig4]  # repro.registry.figures.SPECS
    uniqueItems: true
# registry:end
  train:
    description: >-
      Train missing runs (true), build from the runs present (false), or null for the
      scale's default (false where its runs are committed).
    type: ["boolean", "null"]
  check:
    description: Run paper_checks and show its verdicts in the report.
    type: boolean
required: [scale, seeds, figures, train, check]

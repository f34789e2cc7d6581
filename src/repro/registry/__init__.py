"""What is trained and drawn: the experiment registry, the scales, the figure specs and one
run's typed config (`RunConfig`).

Owns: `experiments` (experiment name -> frozen config, scale -> budget, figure -> experiments),
`figures` (each figure one spec: experiments, layout, caption), `config` (experiment x scale x
agent config, resolved and serialised as run.json's "config").
May import: the base modules, `repro.stacking` (goal names) and `repro.agents` (each agent's
config class). Nothing here reads or writes a file.
"""

"""The stages after training: complete runs -> per-figure CSV -> figure, provenance table,
status table, report captions.

Owns: `run_plan` (the runs some figures need and their states), `aggregate`, `plots`,
`provenance`, `status`, `captions`.
May import: everything below it (`repro.registry`, `repro.runs`, `repro.driver`), never a GPU,
benchmark or doc-generator module.
"""

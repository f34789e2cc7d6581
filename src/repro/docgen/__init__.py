"""Generators of the docs' and configs' generated blocks, each with `--write FILE` and
`--check FILE` (a test runs every `--check`): config/schema.yaml's registry part
(`config_schema`), docs/interfaces.md's signatures and columns (`interface_docs`) and
docs/cpu.md's tables (`cpu_summary`). The block mechanism itself is `repro.generated`.

May import: any stage; nothing of the package imports it.
"""

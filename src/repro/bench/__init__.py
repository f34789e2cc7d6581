"""Throughput benchmarks (`repro bench-env`, `repro bench`): the physics ceiling and
training SPS, each row naming its device, versions and commit.

Owns: `throughput`.
May import: everything up to `repro.pipeline`; not `repro.gpu` or `repro.docgen`.
"""

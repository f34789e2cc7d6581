"""One GPU box: slots that let several runs share a card, campaigns that train a figure's
missing runs inside a fixed budget, their calibration, and the archive that brings run
folders back (`repro import`).

Owns: `slots`, `campaign`, `calibration`, `archive`.
May import: everything up to `repro.pipeline`; not `repro.bench` or `repro.docgen`.
"""

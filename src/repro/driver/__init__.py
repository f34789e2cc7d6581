"""The host driver: trains one run or one vmapped seed group chunk by chunk, evaluates and
renders a kept policy.

Owns: `training` (the one host loop: resume, train, evaluate, checkpoint, publish), `multiseed`
(the device program of one seed or a vmapped group), `policy` (kept policies: eval, render).
May import: the base modules, `repro.stacking`, `repro.agents`, `repro.registry`, `repro.runs`.
"""

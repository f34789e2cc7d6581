"""Everything about one run folder `results/<scale>/runs/<experiment>/seed<k>/`: where its
files are, its record (run.json), its state (the done rule), its lock, staging and
publishing, its checkpoint and its metrics.csv.

The entry point is `folder.RunFolder`: one object per run folder that the other stages ask
(its paths, identity, record, state, metrics, kept policy), which holds its lock, staging
and publishing (a kill leaves the folder absent, incomplete or complete) and its checkpoint
(saved, loaded and refused under the resume rule in `checkpoint`'s format), and reads with the
modules below it: `formats` (the folder's file names and errors, metrics.csv and the record
run.json), `done_rule` (complete / incomplete / invalid / absent), `locks` (the `fcntl` lock
a GPU slot shares). Beside it: `checkpoint` (the training state's format; it imports JAX,
so the folder imports it when a checkpoint is asked for), `run_request` (what a training
request may ask, checked before anything is compiled), `preflight` (the GL backend and
video files a render uses).
May import: the base modules and `repro.registry`. No JAX: the Snakefile reads these.
"""

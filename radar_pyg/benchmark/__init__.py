"""The benchmark runner: every method x fold of cross-validation by sequence, and the thesis's tables.

    python -m radar_pyg.benchmark --methods radar_dgcnn,dgcnn --data radarscenes --folds 5 --out DIR

* :mod:`radar_pyg.benchmark.methods` -- a method is a config run by an entry point; ``--data``;
* :mod:`radar_pyg.benchmark.jobs` -- one job (method, fold, seed): its command, folder, state;
* :mod:`radar_pyg.benchmark.launchers` -- local processes or submitit (SLURM);
* :mod:`radar_pyg.benchmark.runner` -- the run: checks, manifest, resume;
* :mod:`radar_pyg.benchmark.progress` -- the progress display: grid, time so far, estimate left;
* :mod:`radar_pyg.benchmark.manifest` -- ``manifest.json``: settings, machine, code, jobs;
* :mod:`radar_pyg.benchmark.collect` -- the per-run results.json files, read back;
* :mod:`radar_pyg.benchmark.tables` -- Tables 5.1/5.3, 5.2, 5.4, 8 and the paired comparison;
* :mod:`radar_pyg.benchmark.complexity` -- parameters, size, time per batch of 4 windows;
* :mod:`radar_pyg.benchmark.plots` -- F1 per epoch, confusion matrices, fold box plot;
* :mod:`radar_pyg.benchmark.quiet` -- no Lightning chatter in the runner's own output.
"""

"""``vse-tune``: noise parameters from logs (Optuna over the batch replay).

Modules: ``space`` (the searched dimensions and how a point becomes parameter
values), ``objective`` (truth and innovation scores of one parameter set on the
decoded bags), ``trial`` (the setup of one run and its trial function),
``study`` (Optuna storage, sampler, worker loop), ``report``
(TUNE.json, TUNED.yaml, TUNE.png), ``cli`` (the command line).
"""

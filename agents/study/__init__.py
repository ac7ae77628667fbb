"""Training studies: seeds times a small hyperparameter grid, each a ``train.py`` run, as Ray
Tune trials (the ``ray`` extra).

- :mod:`~agents.study.config`: the study file (YAML) and each trial's train.py options;
- :mod:`~agents.study.trial`: one trial, Tune's function trainable;
- :mod:`~agents.study.cli`: ``python -m agents.study STUDY.yml``.

Importing this package imports nothing of Ray; the trial and the command line do.
"""

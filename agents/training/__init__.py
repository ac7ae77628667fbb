"""Training helpers for stable-baselines3 runs on lipgym envs.

- :mod:`~agents.training.checkpoints`: atomic checkpoint writes, checked loading;
- :mod:`~agents.training.callbacks`: checkpoints, the fixed-seed evaluation, walking metrics;
- :mod:`~agents.training.hyperparams`: the rl-zoo3-format YAML files in ``agents/``;
- :mod:`~agents.training.vec_env`: vectorized envs pinned to the CPUs;
- :mod:`~agents.training.warm_start`: a new policy initialised from a trained one;
- :mod:`~agents.training.run_config`: what a run records about itself;
- :mod:`~agents.training.cli`: ``train.py``.
"""

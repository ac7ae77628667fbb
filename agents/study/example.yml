# A tiny study: two seeds of PPO on the push env, a few hundred env steps each (a check of
# the machinery, not a measurement):
#   python -m agents.study agents/study/example.yml --out studies/example
# The fields: agents/study/config.py. A real study raises total_timesteps (1e6) and n_envs and
# puts the values to compare into grid, e.g. learning_rate: [1.0e-4, 3.0e-4].
name: example
env: lipgym/G1WalkPush-v0
algo: ppo
seeds: [0, 1]
grid:
  learning_rate: [3.0e-4]
hyperparams:
  n_steps: 128
  batch_size: 64
  n_epochs: 2
train:
  total_timesteps: 256
  n_envs: 1
  no_subproc: true
  checkpoint_freq: 128
  eval_freq: 256
  eval_episodes: 1
  no_progress: true
  env_kwargs:
    max_episode_steps: 100
cpus_per_trial: 1
max_failures: 1

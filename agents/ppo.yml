# PPO for the residual policy, in rl-zoo3's hyperparameter format:
#   python -m rl_zoo3.train --algo ppo --env lipgym/G1WalkPush-v0 --gym-packages lipgym \
#       --conf-file agents/ppo.yml
# train.py reads the same file. Residual start: SB3 initialises the action head with gain 0.01
# (mean action ≈ 0) and log_std_init = -2 keeps the exploration noise at ≈ 0.14 of the action
# scale, so the untrained policy walks like the plan-only controller.
lipgym/G1WalkPush-v0: &residual
  n_envs: 2
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=True, activation_fn=nn.ELU, net_arch=dict(pi=[256, 256], vf=[256, 256]))"

lipgym/G1Walk-v0:
  <<: *residual

# the same on the controller presets (lipgym.control.presets)
lipgym/G1WalkStepAdjust-v0:
  <<: *residual
lipgym/G1WalkPushStepAdjust-v0:
  <<: *residual
lipgym/G1WalkStepTiming-v0:
  <<: *residual
lipgym/G1WalkPushStepTiming-v0:
  <<: *residual
lipgym/G1WalkStepTimingDCM4-v0:
  <<: *residual
lipgym/G1WalkPushStepTimingDCM4-v0:
  <<: *residual
lipgym/G1WalkRecovery-v0:
  <<: *residual
lipgym/G1WalkPushRecovery-v0:
  <<: *residual
lipgym/G1WalkClassic-v0:
  <<: *residual
lipgym/G1WalkPushClassic-v0:
  <<: *residual
lipgym/G1WalkQuickRecovery-v0:
  <<: *residual
lipgym/G1WalkPushQuickRecovery-v0:
  <<: *residual
lipgym/G1WalkCrossOver-v0:
  <<: *residual
lipgym/G1WalkPushCrossOver-v0:
  <<: *residual
lipgym/G1WalkSwingZMP-v0:
  <<: *residual
lipgym/G1WalkPushSwingZMP-v0:
  <<: *residual
lipgym/G1WalkStanceYaw-v0:
  <<: *residual
lipgym/G1WalkPushStanceYaw-v0:
  <<: *residual
lipgym/G1WalkSidestep-v0:
  <<: *residual
lipgym/G1WalkPushSidestep-v0:
  <<: *residual

# SAC for the residual policy (rl-zoo3 format; see agents/ppo.yml).
lipgym/G1WalkPush-v0: &residual
  n_envs: 2
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(log_std_init=-3.0, net_arch=[256, 256])"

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

# agents/ppo.yml with smaller policy updates: the first residual run (ppo.yml, learning rate
# 3e-4) moved the policy by approx_kl ≈ 0.2 per update (the exploration std is only 0.135, so
# small mean changes are large in KL) and its deterministic evaluation thrashed around the
# plan-only level; here learning rate 1e-4 and an early stop of the epochs at KL 0.05.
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
  learning_rate: !!float 1e-4
  target_kl: 0.05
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

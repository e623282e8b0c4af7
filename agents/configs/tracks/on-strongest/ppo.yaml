# PPO, track on-strongest: a torque residual on the strongest model-based stack (aaca-cc-afc-ef) on
# DDHLSResidual-v3; the error-feedback rounding of the stack rounds the total command (base plus residual).
# From the on-aaca track's ppo.yaml (256 envs x 32 steps, minibatch 4096, 4 epochs) with the settings of a
# residual on a base that tracks at nanometres (as ppo_cc.yaml): a small authority and exploration, the tracking
# term scored against the base alone on a replay of the episode (relative_reward), the effort and rate weights
# / 100 so that the tracking term stays the dominant one, and 0.5 s of the stack alone before the residual acts
# (base_warmup_s; the metrics' settling window). Without the warm-up the episode's first half second, where the
# stack's cancellers converge and the error is many times its settled value, is most of the tracking term: PPO
# then learns to trade settled error for that transient (4 M steps: 1.7x the stack's settled RMS).
algo: ppo
name: ppo_strongest         # models are named ppo_strongest_seed<k>
env_id: ddhls_gym/DDHLSResidual-v3
env_kwargs:
  task: random              # the training distribution (ddhls_gym.envs.tasks)
  episode_s: 1.5            # 0.5 s of the stack alone, then 1 s with the residual
  base_warmup_s: 0.5
  base_controller: aaca-cc-afc-ef
  residual_action: torque
  residual_scale: 0.002     # fraction of peak torque
  residual_rate_weight: 1.0e-4
  reward:                   # the env's effort and rate weights / 100
    effort: 1.0e-5
    rate: 1.0e-4
  relative_reward: true     # tracking scored against the base alone on a replay of the episode
  observe_bias_speed: true
  info_level: minimal       # sb3 deep-copies info every step; dynamics, reward and observation do not depend on it
randomize: default        # the v3 environment's default domain randomisation
n_envs: 256
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
  activation_fn: tanh
hyperparams:
  n_steps: 32
  batch_size: 4096
  n_epochs: 4
  learning_rate: 3.0e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
eval:
  freq: 50000               # environment steps between validation runs
  checkpoint_freq: 250000

# The torque residual of package 0.9.0 and earlier (agents/configs/ppo.yaml then): the configuration of the
# models shipped up to 0.9.0. An experiment of docs/benchmark.md ("Residual configurations").
# PPO residual on DDHLSResidual-v2 (rl-zoo3 style: one file per algorithm).
# Chosen on the validation set (docs/benchmark.md, "Hyperparameter search"; the search: docs/search.md).
algo: ppo
name: ppo_torque
env_id: ddhls_gym/DDHLSResidual-v2
env_kwargs:
  task: random              # the training distribution (ddhls_gym.envs.tasks)
  episode_s: 1.0
  residual_scale: 0.01      # fraction of peak torque (0.04 N·m)
  info_level: minimal       # sb3 deep-copies info every step; dynamics, reward and observation do not depend on it
randomize: default        # DDHLS-v2 DEFAULT_SPEC_V2: friction, mass, inertia, motor class, phases, ambient, load, bias
n_envs: 8
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -1.0
  activation_fn: tanh
hyperparams:
  n_steps: 500
  batch_size: 500
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
eval:
  freq: 20000               # environment steps between validation runs
  checkpoint_freq: 50000

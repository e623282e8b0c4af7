# The torque residual of package 0.9.0 and earlier (agents/configs/sac.yaml then): the configuration of the
# models shipped up to 0.9.0. An experiment of docs/benchmark.md ("Residual configurations").
# SAC residual on DDHLSResidual-v2 (rl-zoo3 style). No uniform random warm-up: until
# learning_starts the zero-initialised policy acts (with its own small exploration noise).
# Chosen on the validation set (docs/benchmark.md, "Hyperparameter search"; the search: docs/search.md).
algo: sac
name: sac_torque
env_id: ddhls_gym/DDHLSResidual-v2
env_kwargs:
  task: random
  episode_s: 1.0
  residual_scale: 0.01
  info_level: minimal       # sb3 deep-copies info every step; dynamics, reward and observation do not depend on it
randomize: default        # DDHLS-v2 DEFAULT_SPEC_V2: friction, mass, inertia, motor class, phases, ambient, load, bias
n_envs: 4                 # 4 transitions per gradient step: 4x the throughput of n_envs 1
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
hyperparams:
  learning_rate: 3.0e-4
  buffer_size: 200000
  learning_starts: 4000
  batch_size: 256
  tau: 0.01
  gamma: 0.9
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  target_entropy: -4.0
eval:
  freq: 10000
  checkpoint_freq: 25000

# TQC residual on DDHLSResidual-v2 (rl-zoo3 style), from sac.yaml: the same environment, normalisation,
# networks, buffer, warm-up (no uniform random warm-up: until learning_starts the zero-initialised policy acts
# with its own small exploration noise), learning rate, tau, gamma and target entropy, so that the two differ by
# TQC's distributional critic alone. Its settings are sb3-contrib's defaults: 25 quantiles per critic (as in
# Kuznetsov et al. 2020) with the 2 highest of each critic dropped from the target (the overestimation control
# TQC is for), and 2 critics (the paper's 5 would be 2.5 times the critic work per step).
algo: tqc
env_id: ddhls_gym/DDHLSResidual-v2
env_kwargs:
  task: random
  episode_s: 1.0
  residual_scale: 0.01
  info_level: minimal       # sb3 deep-copies info every step; dynamics, reward and observation do not depend on it
  observe_bias_speed: true  # the loop's phase and the gain it allows depend on the harmonic's frequency
  residual_action: harmonic_phased
  harmonic_gate: true       # the canceller's noise gate: no harm where nothing periodic is left
randomize: default        # DDHLS-v2 DEFAULT_SPEC_V2: friction, mass, inertia, motor class, phases, ambient, load, bias
n_envs: 4                 # 4 transitions per gradient step, as sac.yaml
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0        # the initial σ of every action (set as the bias of the zeroed log-std layer)
  n_critics: 2
  n_quantiles: 25
hyperparams:
  learning_rate: 3.0e-4
  buffer_size: 200000
  learning_starts: 4000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  target_entropy: -8.0      # sb3's default -dim for the 8 actions, as sac.yaml
  top_quantiles_to_drop_per_net: 2
eval:
  freq: 10000
  checkpoint_freq: 25000

# TRPO residual on DDHLSResidual-v2 (rl-zoo3 style), from ppo_small_batch.yaml: the same environment, normalisation, policy
# network (PPO's and TRPO's policy is the same ActorCriticPolicy, its action layer zero-initialised), gamma (0.995,
# as for every adaptive-law residual) and GAE. The departures are TRPO's update, at sb3-contrib's defaults: a
# natural-gradient policy step bounded by target_kl = 0.01, found by conjugate gradient (15 steps, damping 0.1)
# and a line search (factor 0.8, at most 10 tries), and the critic fitted on its own with Adam (learning rate
# 1.0e-3, 10 passes per rollout in minibatches of 500) instead of PPO's joint clipped objective. One policy step
# per rollout: the rollout is 8 environments x 500 steps, 4000 transitions (half an episode per environment,
# GAE bootstraps the rest) for each KL-bounded step.
algo: trpo
env_id: ddhls_gym/DDHLSResidual-v2
env_kwargs:
  task: random              # the training distribution (ddhls_gym.envs.tasks)
  episode_s: 1.0
  residual_scale: 0.01      # fraction of peak torque (0.04 N·m)
  info_level: minimal       # sb3 deep-copies info every step; dynamics, reward and observation do not depend on it
  observe_bias_speed: true  # the loop's phase and the gain it allows depend on the harmonic's frequency
  residual_action: harmonic_phased
  harmonic_gate: true       # the canceller's noise gate: no harm where nothing periodic is left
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
  learning_rate: 1.0e-3     # the critic's (TRPO's policy step is set by target_kl)
  gamma: 0.995
  gae_lambda: 0.95
  target_kl: 0.01
  cg_max_steps: 15
  cg_damping: 0.1
  line_search_shrinking_factor: 0.8
  line_search_max_iter: 10
  n_critic_updates: 10
eval:
  freq: 20000               # environment steps between validation runs
  checkpoint_freq: 50000

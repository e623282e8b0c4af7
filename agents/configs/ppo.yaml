# PPO residual on DDHLSResidual-v2 (rl-zoo3 style: one file per algorithm), large batches for the batched env.
# The residual acts through the loop-phased harmonic law (residual_action harmonic_phased, docs/environment.md),
# chosen over the torque residual on the validation set (docs/benchmark.md, "Residual configurations"); gamma 0.995
# as for every adaptive-law residual: a gain acts on the error over hundreds of periods; learning rate, clip range
# and GAE lambda are the torque residual's (chosen on the validation set: docs/search.md).
# Batches: 256 envs step as one batch (BatchedVecEnv); a rollout of 256 x 32 = 8192 steps (GAE bootstraps past it),
# two minibatches of 4096, 4 epochs: 8 gradient steps per 8192 samples where the small-batch settings
# (ppo_small_batch.yaml: 8 envs x 500, minibatch 500, 10 epochs) take 80 per 4000. Chosen by measurement (docs/training.md):
# about 11x the small-batch trainer's env-steps/s, and 5 seeds x 400 000 steps as good on the validation set.
algo: ppo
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
n_envs: 256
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
  freq: 20000               # environment steps between validation runs
  checkpoint_freq: 50000

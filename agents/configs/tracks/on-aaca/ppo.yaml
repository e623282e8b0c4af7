# PPO, track on-aaca: a residual on AACA on DDHLSResidual-v3 (the v3 plant: a 4 kHz servo loop under the 1 kHz
# agent, the drive's torque interface and current-sensor errors): the settings of ../../ppo.yaml (the loop-phased
# harmonic law with its noise gate) on the v3 environment, unchanged.
algo: ppo
name: ppo_v3                # models are named ppo_v3_seed<k>; compare groups them apart from ppo
env_id: ddhls_gym/DDHLSResidual-v3
env_kwargs:
  task: random              # the training distribution (ddhls_gym.envs.tasks)
  episode_s: 1.0
  residual_scale: 0.01      # fraction of peak torque (0.04 N·m)
  info_level: minimal       # sb3 deep-copies info every step; dynamics, reward and observation do not depend on it
  observe_bias_speed: true  # the loop's phase and the gain it allows depend on the harmonic's frequency
  residual_action: harmonic_phased
  harmonic_gate: true       # the canceller's noise gate: no harm where nothing periodic is left
randomize: default        # the v3 environment's default domain randomisation (randomize=True)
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

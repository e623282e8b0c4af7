# TD3 residual on DDHLSResidual-v2 (rl-zoo3 style). No uniform random warm-up (see sac.yaml);
# exploration is Gaussian action noise of 0.05 residual units.
algo: td3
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
action_noise_std: 0.05
hyperparams:
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 4000
  batch_size: 256
  tau: 0.005
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  policy_delay: 2
eval:
  freq: 10000
  checkpoint_freq: 25000

# RecurrentPPO residual on DDHLSResidual-v2 (algo recurrent-ppo; rl-zoo3 style), from ppo_small_batch.yaml: the same
# environment, normalisation, learning rate, gamma (0.995, as for every adaptive-law residual), GAE and
# clipping. The departures:
# - an LSTM of 64 units, as wide as the PPO configs' layers (sb3-contrib's default is 256), in front of one hidden
#   layer of 64 (the PPO configs have two; the LSTM takes the place of the first): a modest memory for what one
#   observation does not show; the critic has an LSTM of its own (enable_critic_lstm, sb3-contrib's default);
# - n_steps 1000, one whole episode (1.0 s at 1 ms) per environment and rollout, so that a rollout holds whole
#   episodes (unless one terminates early), each from the zero state evaluation starts from (a rollout of a
#   fraction of an episode would train the LSTM on pieces of episodes only); 4 environments: 4000 transitions
#   per update;
# - batch_size 1000 and 10 epochs (sb3-contrib's default): minibatches of an episode's length, 4 per epoch, so
#   that the LSTM is trained through time over sequences of up to an episode (sb3-contrib cuts a minibatch at
#   episode and environment boundaries, each piece starting from the state stored for it).
# sb3-contrib's update steps the LSTM one time step at a time over every sequence holding an episode start, so
# its cost grows with the number of minibatches per epoch: docs/training.md.
algo: recurrent-ppo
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
n_envs: 4
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
policy: MlpLstmPolicy
policy_kwargs:
  net_arch: [64]
  lstm_hidden_size: 64
  n_lstm_layers: 1
  enable_critic_lstm: true
  log_std_init: -1.0
  activation_fn: tanh
hyperparams:
  n_steps: 1000
  batch_size: 1000
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
eval:
  freq: 20000               # environment steps between validation runs
  checkpoint_freq: 50000

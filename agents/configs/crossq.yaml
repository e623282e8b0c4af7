# CrossQ residual on DDHLSResidual-v2 (rl-zoo3 style), from sac.yaml: the same environment, normalisation,
# actor, buffer, warm-up (no uniform random warm-up: the zero-initialised policy acts until learning_starts),
# gamma and target entropy. The departures are CrossQ's own (Bhatt et al. 2024; sb3-contrib's defaults):
# - no target networks (no tau): the critic sees the current and next states in one batch through its
#   BatchRenorm layers instead;
# - learning rate 1.0e-3 and an actor update every 3rd critic update (policy_delay 3); Adam with beta1 = 0.5
#   (sb3-contrib's default when optimizer_kwargs is not set, so it is not set here);
# - critics wider than the actor ([256, 256]: the method relies on wide batch-normalised critics; sb3-contrib's
#   default, [1024, 1024], has 16 times the arithmetic in its hidden-to-hidden layer, on one CPU thread), the
#   actor keeping sac.yaml's [64, 64];
# - renorm_warmup_steps 5000 (the batch-norm phase of the BatchRenorm paper, Ioffe 2017) instead of
#   sb3-contrib's 100000. The count is of a layer's training passes: one per gradient step for the critics
#   (a quarter of the environment steps here: 4 envs, train_freq 1), one per actor update (a third of those)
#   for the actor. 100000 would keep every layer on batch statistics for the whole of a 100 k-step run (the
#   budget of the shipped SAC policies: 25 k gradient steps); 5000 ends the critics' warm-up after 20 k
#   environment steps and the actor's after 60 k.
# The actor's BatchRenorm layers act with their running statistics when it is evaluated (sb3's eval mode;
# the weights-only loader does the same).
algo: crossq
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
  net_arch:
    pi: [64, 64]
    qf: [256, 256]
  log_std_init: -2.0        # the initial σ of every action (set as the bias of the zeroed log-std layer)
  batch_norm: true
  batch_norm_momentum: 0.01
  batch_norm_eps: 0.001
  renorm_warmup_steps: 5000
hyperparams:
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 4000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_delay: 3
  ent_coef: auto
  target_entropy: -8.0      # sb3's default -dim for the 8 actions, as sac.yaml
eval:
  freq: 10000
  checkpoint_freq: 25000

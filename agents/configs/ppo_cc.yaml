# PPO residual on DDHLSResidual-v2 on top of AACA+CC (AACA with adaptive cogging compensation).
# Set for a base that tracks at nanometres (docs/benchmark.md, "What it says"): a smaller residual
# authority and exploration, reward weights scaled so that the tracking term (e/100 nm)^2 stays the
# dominant one, and a 0.5 s warm-up of AACA+CC alone per episode. Chosen on DDHLSResidual-v1 (where
# AACA+CC tracked at about 1 nm) over two attempts with ppo.yaml's settings by the validation set's RMS.
# The residual acts through the loop-phased harmonic law on the motors' ripple alone (AACA+CC adapts the
# cogging itself), chosen over the torque residual on the validation set (docs/benchmark.md, "Residual
# configurations"); gamma 0.995, as for every adaptive-law residual.
algo: ppo
name: ppo_cc                # models are named ppo_cc_seed<k>; compare groups them apart from ppo
env_id: ddhls_gym/DDHLSResidual-v2
env_kwargs:
  task: random              # the training distribution (ddhls_gym.envs.tasks)
  episode_s: 1.5            # 0.5 s of AACA+CC alone (its cogging estimate converges), then 1 s with the residual
  base_warmup_s: 0.5
  residual_scale: 0.002     # fraction of peak torque (0.008 N·m, 1.3x the cogging amplitude)
  residual_rate_weight: 1.0e-4
  reward:                   # the env's effort and rate weights / 100
    effort: 1.0e-5
    rate: 1.0e-4
  info_level: minimal       # sb3 deep-copies info every step; dynamics, reward and observation do not depend on it
  observe_bias_speed: true  # entry 27: a correction placed by shaft angle needs the bias speed to be placed in time
  relative_reward: true     # tracking scored against AACA alone on a replay of the episode (the benchmark's ratio)
  residual_action: harmonic_phased
  harmonic_gate: true       # the canceller's noise gate: no harm where nothing periodic is left
  residual_harmonics: [ripple]
  aaca_gains:
    cogging_compensation: true
randomize: default        # DDHLS-v2 DEFAULT_SPEC_V2: friction, mass, inertia, motor class, phases, ambient, load, bias
n_envs: 8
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
  n_steps: 500
  batch_size: 500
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

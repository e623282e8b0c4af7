# rl-zoo3 hyperparameters of SAC on ddhls_gym/DDHLSResidual-v2, generated from agents/configs/sac.yaml
# by `python -m ddhls_gym.agents.zoo` (tests/agents/test_zoo.py checks the shipped files against it).
#
# Train with the settings of `ddhls-gym train` (docs/ecosystem.md):
#
#   python -m rl_zoo3.train --algo sac --env ddhls_gym/DDHLSResidual-v2 --gym-packages ddhls_gym \
#     --conf-file agents/configs/zoo/sac.yml --eval-env-kwargs residual_scale:0.01 'info_level:"minimal"' observe_bias_speed:True \
#     'residual_action:"harmonic_phased"' harmonic_gate:True --eval-freq 10000 --save-freq 25000 --num-threads 1 --device cpu --seed 0
#
# What differs from `ddhls-gym train`:
# - Model selection: ddhls-gym train evaluates on the six validation cases of
#   ddhls_gym.agents.validation (fixed references, plants and seeds, 1.5 s each); the zoo's
#   EvalCallback plays --eval-episodes episodes of these env_kwargs (or of --eval-env-kwargs, one
#   setting for all), so its best_model.zip is chosen on other episodes.
# - Output: the zoo's run folder (<log-folder>/<algo>/ddhls_gym-DDHLSResidual-v2_<k>/: the model
#   zip, best_model.zip, rl_model_<steps>_steps.zip, vecnormalize.pkl, config.yml), not the model
#   directory (metadata.json, policy.pth, normalization.npz) that ddhls-gym evaluate/compare load.
# - Environments: the zoo steps n_envs single envs in a DummyVecEnv; ddhls-gym train steps them as
#   one batch (ddhls_gym.agents.vec_env.BatchedVecEnv), with the same numbers and faster.
# - n_timesteps: ddhls-gym train takes --timesteps; this is the budget of the shipped policies
#   (docs/benchmark.md). --eval-freq and --save-freq in the command above stand for eval.freq and
#   eval.checkpoint_freq.
# - policy: ddhls_gym.agents.zoo.ResidualSACPolicy is sb3's MlpPolicy with the zero-initialised last
#   layer of ddhls_gym.agents.algorithms (the zoo has no key for an initialisation); the model zip
#   names this class, so loading it needs ddhls_gym installed.
# - callback: the zoo builds sb3's SAC; ddhls_gym.agents.zoo.PolicyWarmup turns it into ResidualSAC
#   before the first step (policy actions, not uniform draws, until learning_starts).
ddhls_gym/DDHLSResidual-v2:
  n_envs: 4
  n_timesteps: 100000
  policy: ddhls_gym.agents.zoo.ResidualSACPolicy
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-2.0)
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  env_kwargs:
    task: random
    episode_s: 1.0
    residual_scale: 0.01
    info_level: minimal
    observe_bias_speed: true
    residual_action: harmonic_phased
    harmonic_gate: true
    randomize: true
  learning_rate: 0.0003
  buffer_size: 200000
  learning_starts: 4000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  target_entropy: -8.0
  callback: ddhls_gym.agents.zoo.PolicyWarmup

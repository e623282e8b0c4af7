"""``ddhls_gym/DDHLS-v2`` (and the deprecated ``-v1``): nanometre tracking with the dual-drive lead screw."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ddhls_gym.envs.core import T_REWARD, T_STEP, T_TERMINATED, T_TRUNCATED, check_action
from ddhls_gym.envs.episode import EpisodeOptions, check_seed, draw_episode, prepare_options
from ddhls_gym.envs.settings import INFO_LEVELS, RENDER_MODES, EnvSettings
from ddhls_gym.errors import ResetNeededError
from ddhls_gym.task.observation import OBS_HIGH, OBS_LOW

__all__ = ["INFO_LEVELS", "DDHLSEnv", "DDHLSEnvV1", "DDHLSEnvV3"]

_ACTION_SHAPE = (2,)


class DDHLSEnv(gym.Env):
    r"""Track a nanometre-scale table reference with a dual-drive hydrostatic lead screw feed system.

    ## Description
    A screw (servo motor S, rolling support bearings) and a hydrostatic nut (servo motor N,
    hydrostatic journal/thrust bearings) both turn fast in the same direction; the table on an LM
    rolling guide moves at the difference, ``x = P/(2π)(θ_s − θ_n)``. The agent commands both motor
    torques every millisecond and must make the table follow a reference x_d(t) — constant feeds of
    100 nm/s to 10 µm/s, reversals, micro-steps — against LuGre friction in the rolling parts,
    temperature-dependent oil-film drag in the hydrostatic parts, motor cogging and sensor noise.
    The plant is documented in ``docs/physics.md``; this environment in ``docs/environment.md``.

    The plant of v2 is ``ddhls_gym/data/plant_v2.toml``: the compliant drive train (table on the axial
    stiffness chain, 345 Hz), one control period of computation delay (the action of step k acts during
    step k + 1), screw thermal growth seen by the grating, motors of the compensated class (cogging
    0.31 % of rated, ripple at 24 per revolution) with their own bearings, a current loop with torque
    resolution and dead zone, dwell-time stiction, capillary oil flow and a supply chiller at 20 °C.

    The nut follows the bias ``θ_n^d = θ0(t)`` and the screw ``θ_s^d = θ0(t) + x_d/p``, with
    ``θ0 = ω0 t`` for a constant bias speed ω0 and ``θ0 = ∫₀ᵗ ω0`` for a schedule. ω0 is the kwarg
    ``bias_rad_s`` or ``bias_schedule`` if given, else the case's (``macro-speed`` and some
    ``thermal`` cases), else a randomised one (``randomize``), else the rule
    ``max(2π rad/s, 10·max|v_d|/p)``. In ``drive_mode="single"`` the nut is locked (conventional drive):
    ω0 = 0 and the nut command is ignored.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: torque commands normalised to each motor's peak torque (4 N·m).

    | index | action | min | max |
    |---|---|---|---|
    | 0 | screw motor torque / peak | -1 | 1 |
    | 1 | nut motor torque / peak (ignored in single drive) | -1 | 1 |

    Finite values outside [-1, 1] saturate at the bound, as a real drive does (the step equals the
    step with the clipped action, bit for bit). NaN/inf, a shape other than (2,), or anything but real
    numbers (a complex, boolean, string or object array) raise ``InvalidActionError`` (a
    ``PlantInputError``, so a ``ValueError``) before any state changes (the delay queue included). With the
    v2 plant's delay the action is applied one period later; reward, observation entries 21–22 and
    ``info`` refer to the action commanded.

    ## Observation Space
    ``Box(low, high, (23,), float32)`` with finite bounds (values are clipped to them). Errors are
    in units of 100 nm (1 nm = 0.01), speeds in units of 10 µm/s of table-equivalent speed
    (``p·ω``), so float32 keeps picometre detail. Measured signals only (grating, encoders, oil
    thermometers).

    | index | observation | scale | bound |
    |---|---|---|---|
    | 0 | table error x_d − x_grating | 100 nm | ±1000 |
    | 1 | nut angle error p(ω0 t − θ_n,enc) | 100 nm | ±1000 |
    | 2 | screw speed error p(ω_s^d − ω̂_s) (encoder difference) | 10 µm/s | ±1e4 |
    | 3 | nut speed error p(ω0 − ω̂_n) | 10 µm/s | ±1e4 |
    | 4 | reference velocity v_d | 10 µm/s | ±1e4 |
    | 5 | reference acceleration a_d | 1e-4 m/s² | ±1e4 |
    | 6–10 | preview x_d(t + j dt) − x_d(t), j = 1..5 | 100 nm | ±1000 |
    | 11–14 | sin, cos of the screw and nut encoder angles | 1 | ±1 |
    | 15–18 | sin, cos of N_cog × the screw and nut encoder angles | 1 | ±1 |
    | 19–20 | oil temperature of thread film and nut bearings, (T − 20 °C)/10 K | 10 K | ±20 |
    | 21–22 | previous (clipped) action | 1 | ±1 |

    ## Rewards
    ``r = −min((e/100 nm)², 100) − 0.5·10⁻³|a|² − 0.5·10⁻²|a − a_prev|²`` with e the *true* tracking
    error x_d − x (the benchmark's metric); so r ∈ [−100.041, 0] per step (effort ≤ 10⁻³, rate ≤ 0.04). The terms are in
    ``info["reward_terms"]`` and sum to the reward exactly. On termination the step also gets
    ``(remaining steps) × (−100.041)``, the worst case for the rest of the episode, so ending early
    never pays.

    ## Starting State
    Both shafts at the bias speed in steady sliding (bristles at their steady offsets, motor torques
    balancing friction, the delay queue holding those torques), table at x = 0, oil at ambient
    (``oil_temperature_c`` or the case overrides).

    ## Info
    ``time_s``, ``reference_position_m``, ``table_position_m`` (true, with deflection and growth),
    ``tracking_error_m``, ``measured_tracking_error_m``, ``screw_speed_rad_s``, ``nut_speed_rad_s``,
    ``motor_torque_n_m`` (applied ``[screw, nut]``), ``oil_temperature_c`` and ``oil_viscosity_pa_s``
    (``thread_film``, ``nut_bearings``; temperatures also ``supply``), ``friction_torque_n_m`` (every
    component, force components reflected to the screw, the motors' bearings included) and
    ``reward_terms``. v1 names the torques ``motor_torque_nm``/``friction_torque_nm`` and has no
    ``supply`` or motor-bearing entries.

    ## Episode End
    Termination (``terminated=True``), reason in ``info["episode_metrics"]["termination_reason"]``:
    |x| > 50 mm travel; a shaft above 314 rad/s; |e| > 20 µm; oil above 60 °C. Truncation
    (``truncated=True``) only when the reference ends (``episode_s`` for the random task, the case's
    or CSV file's duration otherwise). Calling ``step`` after either raises ``ResetNeededError``.
    At the end ``info["episode_metrics"]`` holds rms/max/mean/p95 absolute error [nm] after the
    settling window (``settle_s``, default 0.5 s) and ``terminated``.

    ## Arguments
    ``gym.make("ddhls_gym/DDHLS-v2", task="random", reference=None, plant=None, drive_mode="dual",
    randomize=False, render_mode=None, bias_rad_s=None, bias_schedule=None, episode_s=2.0, settle_s=0.5,
    oil_temperature_c=None, limits=None, reward=None, control_period_s=None, info_level="full")``

    - ``task``: ``"random"`` (the training distribution, see ``ddhls_gym.envs.tasks``) or a case name
      such as ``"low-speed/1um_s"``.
    - ``reference``: a CSV path (``time_s,position_m``), a mapping ``{"kind": ..., ...}`` or a
      ``Reference``; overrides ``task``.
    - ``plant``: a plant TOML path or a mapping of sections (``docs/parameters.md``), read onto the v2
      plant (absent keys keep its values); a ``PlantParams`` is used as it is. On v1: read onto the
      defaults, and the compliant drive train, computation delay or screw growth raise ``ConfigError``.
    - ``task``: the case names are those of the version's suites (``ddhls-gym suites``; v1: the v0 suites).
    - ``bias_rad_s``: a constant bias speed (0, 300] rad/s; ``bias_schedule``: a bias speed that changes
      during the run, 1–8 knots ``[[0, ω0], [t1, ω1], ...]`` [s, rad/s], linear between knots and held
      after the last (``ddhls_gym.physics.bias_schedule``; give at most one of the two). The
      observation's nut error and speed errors use ω0(t) and θ0(t); ``evaluate`` gives AACA the same
      schedule (its shaft-speed references follow it).
    - ``randomize``: ``False``, ``True`` (the version's default spec) or a spec mapping
      (``docs/environment.md``).
    - ``limits`` / ``reward``: mappings overriding ``TaskLimits`` / ``RewardWeights`` fields.
    - ``info_level``: ``"full"`` (every documented ``info`` key) or ``"minimal"`` (``time_s`` and
      ``tracking_error_m`` only, plus ``episode_metrics`` at the end): stable-baselines3's
      ``DummyVecEnv`` deep-copies every step's ``info``, which costs more than the physics; the
      training configs use ``"minimal"``. Observations, rewards and dynamics do not depend on it.
    - ``control_period_s``: the control period (default 1 ms, the plant file's); the physics sub-steps
      scale with it so their length stays 125 µs.
    - ``reset(seed=..., options=...)``: options (a mapping or None) may carry ``reference``, ``plant``,
      ``task``, ``oil_temperature_c`` for that episode, and ``plant_overrides`` (dotted plant keys set after
      the case's plant condition, as the disturbance-free bound of a case needs); anything else, or a seed
      that is not None or a non-negative integer, raises ``ConfigError``. Both are checked before anything changes, so a
      refused reset leaves the environment (its generator included) as it was.
    - Every argument is checked at construction; an invalid one raises ``ConfigError`` (a
      ``ValueError``) naming it (``limits.travel_m``, ``reward.cap``, ``render_mode``, ...).

    >>> import gymnasium as gym, ddhls_gym
    >>> env = gym.make("ddhls_gym/DDHLS-v2", task="low-speed/1um_s")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (23,)

    ## Version History
    - v2 (ddhls-gym 0.6.0): the ``bias_schedule`` argument (default None, every number unchanged) and the
      ``thermal/bias_change`` case.
    - v2: the v2 plant (above), the v2 suites (``macro-speed``, ten-minute ``thermal`` runs, motor classes
      and a light screw shaft in ``robust``), a default randomisation over motor class and bias speed,
      torque ``info`` keys in ``_n_m``; observation layout, action and reward as v1. v1 models do not
      load on v2 (``ModelMismatchError``).
    - v1 (deprecated, still registered): the rigid, undelayed plant of the parameter defaults; faster
      plant kernel; cogging evaluated at the mid-point angle of the mid-point velocity, and evaluation
      reordered (trajectories differ from v0; see ``docs/environment.md``). Package 0.3
      rearranged the kernel's arithmetic again, same dynamics: trajectories agree with 0.2's to
      rounding, not bit for bit.
    - v0: initial version.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}
    #: The environment version this class implements (its plant preset, suites and ``info`` keys).
    version = 2

    def __init__(self, **kwargs: Any) -> None:
        # the arguments and their defaults are EnvSettings' fields (see "Arguments" above)
        self._configure(EnvSettings.from_kwargs(kwargs, self.version))

    def _configure(self, settings: EnvSettings) -> None:
        """Build the environment from its validated settings (a subclass with more arguments extends this)."""
        self.settings = settings
        self.info_level = settings.info_level
        self.config = settings.episode
        self.render_mode = settings.render_mode
        self.core = settings.task_batch(1)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)
        self._needs_reset = True
        self.episode = None  # the draws of the current episode (ddhls_gym.envs.episode.Episode)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; see the class docstring for ``options``.

        The seed and the options are checked before anything changes: a reset refused for either
        (``ConfigError``) leaves the environment, its generator included, as it was.
        """
        prepared = prepare_options(self.config, options)
        self._check_options(prepared)
        seed = check_seed(seed)
        saved = self._np_random, self._np_random_seed
        # (a seeded reset replaces the generator and leaves the old one untouched; an unseeded one draws from it)
        state = saved[0].bit_generator.state if seed is None and saved[0] is not None else None
        super().reset(seed=seed)
        try:
            episode = draw_episode(self.config, self.np_random, prepared)
        except BaseException:  # a draw refused (e.g. a randomised plant outside its range): undo the draws
            self._restore_generator(saved, state)
            raise
        try:
            self.core.reset_env(0, episode.reference, episode.params, bias_rad_s=episode.bias_rad_s,
                                oil_temperature_c=episode.oil_temperature_c, table_force_n=episode.table_force_n,
                                noise_key=episode.noise_key, bias_schedule=episode.packed_schedule)
        except BaseException:  # e.g. no steady start: the episode's page is gone, so only a reset may follow
            self._restore_generator(saved, state)
            self._needs_reset = True
            raise
        self.episode = episode
        self._needs_reset = False
        return self.core.obs[0].copy(), self._info()

    def _check_options(self, prepared: EpisodeOptions) -> None:
        """Refuse (``ConfigError``) a reset's prepared options before anything changes; a subclass adds its rules."""

    def _restore_generator(self, saved: tuple[Any, Any], state: Any) -> None:
        """Put back the generator (and its state) that a refused reset replaced or drew from."""
        self._np_random, self._np_random_seed = saved
        if state is not None:
            saved[0].bit_generator.state = state

    def _info(self) -> dict[str, Any]:
        return self.core.info_dict(0) if self.info_level == "full" else self.core.info_minimal(0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance one control period."""
        if self._needs_reset:
            raise ResetNeededError("step() called after the episode ended (or before reset()); call reset()")
        return self._advance(check_action(action, _ACTION_SHAPE))

    def _advance(self, command: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Step the core with a validated (2,) float64 command; the step's five return values."""
        core = self.core
        core.step(command)  # raises InvalidActionError for NaN/inf before anything moves
        task = core.task[0]
        terminated, truncated = task[T_TERMINATED] != 0.0, task[T_TRUNCATED] != 0.0
        info = self._info()
        if terminated or truncated:
            self._needs_reset = True
            info["episode_metrics"] = core.episode_metrics(0)
        return core.obs[0].copy(), float(task[T_REWARD]), bool(terminated), bool(truncated), info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: reference, position and error [nm] of the episode so far."""
        if self.render_mode != "rgb_array":
            return None
        from ddhls_gym.envs.render import render_episode

        core = self.core
        k = int(core.task[0, T_STEP])
        x_ref = core.refs[0, :k + 1, 0]
        err = core.refs[0, :k + 1, 3]
        return render_episode(np.arange(k + 1) * core.dt, x_ref, x_ref - err, err)


class DDHLSEnvV1(DDHLSEnv):
    """``ddhls_gym/DDHLS-v1`` (deprecated, kept for the models and results published with it).

    The rigid drive train without computation delay (the parameter defaults), the v0 suites
    (``ddhls_gym.task.suites.SUITES_V0``) and ``info`` torques keyed ``_nm``; otherwise as ``DDHLS-v2``
    (``DDHLSEnv``). Gymnasium warns on ``make`` that a newer version exists.
    """

    version = 1


class DDHLSEnvV3(DDHLSEnv):
    r"""``ddhls_gym/DDHLS-v3``: ``DDHLS-v2`` on the v3 plant, whose drive runs a servo loop inside the control period.

    ## Description
    As ``DDHLS-v2`` (``DDHLSEnv``), on the plant ``ddhls_gym/data/plant_v3.toml``: the v2 plant with the drive's
    operating envelope named (``docs/physics.md`` sections 13 and 14). The drive's servo period is 250 µs
    (``drive.servo_period_s``), a quarter of the 1 ms control period, with ``integrator.substeps`` physics
    sub-steps per servo period and one servo period of computation delay; the torque command enters through an
    analog interface (a converter's resolution and input noise); the current loop's sensors add offset and
    gain-mismatch ripple (1× and 2× the electrical frequency) and noise; the screw's support bearings take
    their friction from their preload.

    This environment is the plant at its servo rate: one ``step`` is one servo period (``core.dt`` = 250 µs),
    and a controller stepping it acts at 4 kHz, as the drive's own loop would (``make_aaca`` and ``make_pid``
    take the plant's servo period as their sample time). The agent of the residual environment
    (``DDHLSResidual-v3``) acts at the control period instead, with AACA inside at the servo period.

    ## Action Space, Observation Space, Rewards, Starting State, Episode End, Arguments
    As ``DDHLS-v2``, per servo period: the reward's rate term compares consecutive servo-period commands, the
    observation's speed errors are encoder differences over one servo period, the preview looks 1–5 servo
    periods ahead, and an episode of ``episode_s`` has ``episode_s / 250 µs`` steps. ``plant`` is read onto the
    v3 plant; ``control_period_s`` sets the agent's period of the residual environment and leaves the plant's
    servo step as it is. The suites, the default randomisation, the observation layout and the ``info`` keys
    are v2's.

    ## Version History
    - v3: the v3 plant and its servo period (above); v2 stays the default of ``evaluate`` and ``compare``.
    """

    version = 3

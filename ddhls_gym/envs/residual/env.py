"""``ddhls_gym/DDHLSResidual-v2`` (and the deprecated ``-v1``): a learned residual on top of the AACA baseline."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from ddhls_gym.envs.core import (
    I_T_HB,
    I_T_NUT,
    REWARD_TERMS,
    T_BIAS,
    T_EPISODE,
    T_ESCALE,
    T_R_TERM,
    T_REWARD,
    T_SCHED,
    T_STEP,
    T_TERMINATED,
    T_TRUNCATED,
)
from ddhls_gym.envs.ddhls_env import DDHLSEnv
from ddhls_gym.envs.episode import EpisodeOptions
from ddhls_gym.envs.residual.bias import BiasDecision
from ddhls_gym.envs.residual.reward import residual_reward_terms
from ddhls_gym.envs.residual.shadow import BaseShadow
from ddhls_gym.envs.settings import ResidualEnvSettings
from ddhls_gym.errors import DDHLSError, ResetNeededError
from ddhls_gym.physics.bias_schedule import SCHEDULE_SIZE
from ddhls_gym.task.observation import residual_bounds

__all__ = ["DDHLSResidualEnv", "DDHLSResidualEnvV1", "DDHLSResidualEnvV3"]


class DDHLSResidualEnv(DDHLSEnv):
    r"""Residual policy learning on the DDHLS: the agent corrects the AACA baseline's torque commands.

    ## Description
    The plant, tasks, reward and episode end are those of ``ddhls_gym/DDHLS-v2`` (see its
    documentation). Inside the environment the AACA controller (``baselines.AACAController``, built
    per episode exactly as ``ddhls-gym evaluate --controller aaca`` builds it: designed for the env's
    plant, with that plant generation's tuned constants) computes its command ``a_base`` from each
    observation; the agent's action ``r`` is added to it:

    ``a = clip(a_base + residual_scale · clip(r, −1, 1), −1, 1)``

    so a zero residual reproduces AACA's evaluation bit for bit, and an untrained torque policy whose output is
    zero starts as AACA (residual policy learning, Silver et al. 2018; Johannink et al. 2019). With
    ``"harmonic_phased"`` (below) the null action does that, and a zero output starts from a model-based law.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: the residual for the screw and nut motors in units of
    ``residual_scale`` × peak torque (default 0.01 × 4 N·m = 0.04 N·m). Finite values outside
    [-1, 1] saturate at the bound; the sum saturates at the motors' peak torque, as a real drive
    does. NaN/inf, another shape or anything but real numbers raise ``InvalidActionError`` (a
    ``PlantInputError``) before anything changes.

    With ``residual_action="harmonic"``: ``Box(-1, 1, (8,), float32)``, the targets of the in-phase and
    quadrature amplitudes of each motor's cogging and ripple harmonics (screw cogging sin, cos, screw
    ripple sin, cos, then the nut's). The amplitudes ``A`` follow them through a low-pass,
    ``A ← A + β (clip(u, −1, 1) − A)``, ``β = 1 − exp(−dt / HARMONIC_TAU_S)`` (0.05 s, from 0 at reset), and the
    residual torque of each motor is ``r = clip(Σ A_sin sin(N θ̂⁺) + A_cos cos(N θ̂⁺), −1, 1)`` over its
    two harmonics, θ̂⁺ the encoder angle carried forward to the middle of the period in which the torque
    acts (``ddhls_gym.envs.residual.harmonic``). ``r`` then enters the command as above. With
    ``residual_action="harmonic_adaptation"`` the same space steers an adaptive law instead: each
    harmonic's two actions (a, b) turn and scale the step of its amplitudes against its demodulated error D,
    ``A ← clip(A − g [[a, −b], [b, a]] D, −1, 1)``, g from ``HARMONIC_GAIN_N_M_S``; without an error at a
    harmonic its amplitudes stay where they are.
    With ``residual_action="harmonic_phased"`` the law's angle comes from AACA's linearised loop
    (``ddhls_gym.task.loop_model``) at each harmonic's frequency, and each harmonic's actions (u_g, u_ψ) set its gain
    ``0.5 (1 + u_g)`` and a correction ``u_ψ × 30°`` of that angle; the null action (u_g = −1,
    ``ddhls_gym.envs.residual.base.null_action``) holds the amplitudes at zero.
    With ``bias_action`` the action has one more, last, entry ``u_b``: the bias speed's rate in units of
    ``rate_rad_s2``, acting from the next period (``ddhls_gym.envs.residual.bias``); 0 holds the bias.

    ## Observation Space
    ``Box(low, high, (27,), float32)``: the 23 entries of the ``DDHLS-v2`` observation (same scales;
    entries 21–22 are the previous *applied* command) followed by

    | index | observation | scale | bound |
    |---|---|---|---|
    | 23 | AACA's screw command for this step, a_base[0] | peak torque | ±1 |
    | 24 | AACA's nut command for this step, a_base[1] | peak torque | ±1 |
    | 25 | previous (clipped) screw residual r_prev[0] | residual units | ±1 |
    | 26 | previous (clipped) nut residual r_prev[1] | residual units | ±1 |
    | 27 | bias (macro) speed ω0, ``observe_bias_speed`` only: the episode's (``bias_action``: now) | 20π rad/s | ±10 |
    | m+0, m+1 | error memory (``observe_error_memory``): 2·LPF(z sin Nθ_s), 2·LPF(z cos Nθ_s) | 100 nm | ±2000 |
    | m+2, m+3 | error memory: 2·LPF(z sin Nθ_n), 2·LPF(z cos Nθ_n) | 100 nm | ±2000 |
    | m+4 | error memory: √LPF(z²), the recent RMS table error | 100 nm | ±2000 |
    | h+0 … h+7 | harmonic amplitudes A (a harmonic ``residual_action``), sin, cos per harmonic | residual units | ±1 |
    | h+8 … h+15 | harmonic errors: 2·LPF(z sin Nθ̂), 2·LPF(z cos Nθ̂) per harmonic | 100 nm | ±2000 |

    With the bias speed the observation is ``Box(low, high, (28,), float32)``. The error memory starts
    at m = 27 (28 after the bias speed): z is entry 0, Nθ the motors' cogging harmonics of entries
    15–18 and LPF a first-order low-pass of time constant ``ERROR_MEMORY_TAU_S`` (0.1 s), from zero at
    reset (``docs/environment.md``). The harmonic entries start at h, after every other optional entry,
    in the order of the actions. The cogging and ripple torques repeat
    with the shaft angle, which the observation carries, but the loop delay turns a torque that
    cancels them into one that lags them by ω0 × delay: a memoryless policy needs ω0 to place a
    correction in time. In single-drive mode entry 27 is 0.

    ## Rewards
    Those of ``DDHLS-v2``, computed on the commanded ``a``, plus a residual-smoothness term
    ``−w |r − r_prev|²`` (``residual_rate_weight`` w, default 0.01; r_prev = 0 at reset), so
    ``r ∈ [−100.121, 0]`` per step. Why: the plant model is rigid, with no structural modes; without
    this term learned residuals chatter between ±1 at the 500 Hz Nyquist frequency (an exploratory
    300 k-step PPO run put 99 % of the residual's power above 250 Hz), which no real drive would be
    allowed to do. A smooth 36 Hz correction of amplitude 0.2 costs about 2·10⁻⁵ per step. On
    termination the step also gets ``(remaining steps) × (−8w)``, keeping "ending early never pays"
    (8 is the largest ``|r − r_prev|²`` of clipped residuals).
    ``info["reward_terms"]["residual_rate"]`` holds the term (its termination part is in
    ``"termination"``). ``info["base_action"]`` is AACA's command of the step just taken,
    ``info["residual_action"]`` the clipped residual. With ``bias_action`` the reward also gains the oil-heating
    term ``−heating_weight · min(max(0, T_hot − oil_limit_c), 10)`` (T_hot the hotter film [°C];
    ``info["reward_terms"]["oil_heating"]``; on termination its worst value for every remaining step), and
    ``info["bias_speed_rad_s"]`` is the bias speed ω0 now.

    ## Starting State, Episode End
    As ``DDHLS-v2``. AACA is reset (nominal or file parameters, observers at the steady offset) at
    every reset; it is rebuilt when the episode's bias speed differs from the previous one.

    ## Arguments
    Every ``DDHLS-v2`` argument, plus

    - ``residual_scale`` (0.01): the residual's authority as a fraction of peak torque, in (0, 1];
    - ``aaca_params`` (None): the parameters AACA starts from: a plant TOML path (e.g. ACRFIM's
      ``identify --params-out`` file) or mapping; ``None`` uses the env's ``plant`` as ``evaluate`` does;
    - ``aaca_gains`` (None): a mapping of ``baselines.AACAGains`` fields (over the base's own, if it presets any);
    - ``base_controller`` (``"aaca"``): the registered controller the residual is added to, any that needs no
      model (``base.base_controller_names()``), e.g. ``"aaca-cc-afc-ef"``, the strongest model-based stack; a zero
      residual reproduces its evaluation bit for bit. Not the PID with ``"harmonic_phased"`` or ``bias_action``;
    - ``residual_rate_weight`` (0.01): w of the residual-smoothness reward term, ≥ 0;
    - ``info_level`` (``"full"``): as ``DDHLS-v2``; ``"minimal"`` drops ``base_action`` and the
      reward terms too;
    - ``base_warmup_s`` (0.0): AACA runs alone (zero residual) for this long inside ``reset``, and
      the first observation is the one after it. The steps count towards ``episode_s``, so the
      agent acts in ``episode_s − base_warmup_s``. Use it for an adaptive base that must converge
      first, e.g. AACA+CC (``aaca_gains={"cogging_compensation": True}``). It must be below
      ``episode_s``; 0 (default): no warm-up. Single envs only: the vector entry point
      rejects it;
    - ``observe_bias_speed`` (False): append the episode's bias speed to the observation (entry 27);
    - ``observe_error_memory`` (False): append the five error-memory entries (above);
    - ``residual_action`` (``"torque"``): ``"harmonic"``, ``"harmonic_adaptation"`` or ``"harmonic_phased"`` for
      the harmonic residuals (Action Space above; their 16 observation entries are appended).
      ``info["residual_action"]`` is then the residual torque, and the smoothness term applies to it;
    - ``residual_harmonics`` (``["cogging", "ripple"]``): the harmonics a harmonic residual uses; the
      others add no torque and their observation entries stay 0 (e.g. ``["ripple"]`` on AACA+CC, whose
      own law adapts the cogging);
    - ``harmonic_gate`` (False): weight ``"harmonic_phased"``'s adaptation by a noise gate, as the registered
      ``aaca-afc`` does (``ddhls_gym.task.noise_gate``): a harmonic adapts only where the table error has more
      power at its order than at 2½ orders above it, where no harmonic of the shaft angle lives, from the first
      period (``GATE_WARMUP_S`` = 0: no floor under the weight while the bands settle). On
      a plant with nothing periodic to cancel the untrained law then does no harm (without the gate it follows
      the demodulated noise). Only with ``residual_action="harmonic_phased"``;
    - ``relative_reward`` (False): score tracking against the base controller's own error on the same
      episode: at every reset AACA runs alone (a zero residual) through a copy of the episode (same
      draws, noise and start), and the tracking term becomes ``−min((e / RMS_base)², 100)`` with that
      run's RMS after the settling window (at least 1 nm) instead of 100 nm. A residual then gains as
      much for halving AACA's error where it is a few nanometres as where it is tens, and loses as much
      for doubling it. Each reset costs one episode of the base alone
      (``ddhls_gym.envs.residual.shadow``);
    - ``bias_action`` (None): a mapping of ``ddhls_gym.envs.residual.bias.BiasAction`` fields (``{}`` for the
      defaults: 60–600 rpm, 60 rpm/s, oil limit 22 °C, heating weight 1) makes the bias speed the agent's
      decision, rate-limited and traded against oil heating (the action's last entry, above). Needs
      ``observe_bias_speed=True``, whose entry then shows ω0 now; dual drive and single envs only. A zero
      decision throughout changes no other number.

    >>> import gymnasium as gym, ddhls_gym
    >>> env = gym.make("ddhls_gym/DDHLSResidual-v2", task="low-speed/1um_s")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (27,)

    ## Version History
    - v2: the plant, suites and randomisation of ``DDHLS-v2``; AACA with the v2 plant's tuned constants and
      the phase-compensated cogging law; v0/v1 models do not load (``ModelMismatchError``). Added later,
      off by default so that every v2 number holds: ``observe_bias_speed``, ``relative_reward``,
      ``observe_error_memory``, ``residual_action``, ``residual_harmonics``, ``bias_action``,
      ``harmonic_gate`` and ``base_controller``.
    - v1 (deprecated): the plant of ``DDHLS-v1``; models trained on v0 load on v1 (same observation and action).
    - v0: initial version (``base_warmup_s`` added later, default 0: dynamics unchanged).
    """

    def __init__(self, **kwargs: Any) -> None:
        # the arguments and their defaults are ResidualEnvSettings' fields (see "Arguments" above)
        self._configure(ResidualEnvSettings.from_kwargs(kwargs, self.version))

    def _configure(self, settings: ResidualEnvSettings) -> None:  # type: ignore[override]
        """Build the environment and its base controller from the validated settings."""
        super()._configure(settings)
        self.residual_scale = settings.residual_scale
        self.base_warmup_s = settings.base_warmup_s
        self.residual_rate_weight = settings.residual_rate_weight
        #: Plant steps (servo periods) per agent step; the base controller runs at every one of them.
        self.servo_steps = settings.servo_steps
        self.base = settings.base_controllers(1, self.core.dt)
        self.shadow = BaseShadow(settings, self.core.dt) if settings.relative_reward else None
        #: The bias-speed decision (``bias_action``), else None.
        self.bias = None if settings.bias_action is None else BiasDecision(settings.bias_action, self.core.dt,
                                                                           self.servo_steps)
        low, high = residual_bounds(settings.observe_bias_speed, settings.observe_error_memory,
                                    settings.residual_action != "torque")
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (self.base.action_size,), dtype=np.float32)

    def _check_options(self, prepared: EpisodeOptions) -> None:
        """A reset's episode must last whole agent steps (``ConfigError`` otherwise, before anything changes)."""
        self.settings.check_agent_steps(prepared)

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        return self.base.observation(obs[None])[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (see ``DDHLS-v2``) and AACA's first command."""
        obs, info = super().reset(seed=seed, options=options)
        if self.shadow is not None:  # the tracking term's scale: AACA's own RMS on this episode
            self.core.task[0, T_ESCALE] = self.shadow.error_scale(self.episode)
        self.base.start(0, self.episode.bias_rad_s, obs, self.episode.bias_schedule)
        if self.bias is not None:
            self.bias.start()
        for k in range(round(self.base_warmup_s / self.settings.episode.plant.integrator.control_period_s)):
            _, _, terminated, truncated, _ = self.step(self.base.null_action)  # agent steps of the base alone
            if terminated or truncated:
                raise DDHLSError(f"base_warmup_s = {self.base_warmup_s}: the episode ended during the warm-up "
                                 f"(step {k + 1}, {'terminated' if terminated else 'truncated'})")
            obs, info = self.core.obs[0], self._info()
        return self._observation(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply AACA's command plus the scaled residual for one agent step (``servo_steps`` plant steps)."""
        if self._needs_reset:
            raise ResetNeededError("step() called after the episode ended (or before reset()); call reset()")
        a = self.base.residual(action, (self.base.action_size,))
        if self.bias is not None:  # the last entry is the bias decision, the rest the residual
            u_bias, a = float(a[-1]), a[:self.base.residual_size]
        obs, reward, terminated, truncated, info, base, r = self._servo_steps(a)
        prev = self.base.previous[0]
        rate, extra = residual_reward_terms(float(r[0] - prev[0]), float(r[1] - prev[1]), self.residual_rate_weight,
                                            terminated, self.core.task, self.servo_steps)
        prev[:] = r
        heating = 0.0
        if self.bias is not None:  # before the base's next command, which follows the decided bias
            heating, end = self._decide_bias(u_bias, terminated)
            extra += end
        self.base.advance(0, obs)
        if self.info_level == "full":
            terms = info["reward_terms"]
            terms["residual_rate"] = rate
            terms["termination"] += extra
            info["base_action"] = base
            info["residual_action"] = r
            if self.bias is not None:
                terms["oil_heating"] = heating
                info["bias_speed_rad_s"] = float(self.core.task[0, T_BIAS])
        return self._observation(obs), reward + rate + heating + extra, terminated, truncated, info

    def _servo_steps(self, a: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any], np.ndarray,
                                                     np.ndarray]:
        """The plant steps of one agent step on the validated residual ``a``, held through them.

        Each servo step applies the base controller's command for the newest observation plus the scaled
        residual torque (a harmonic law evaluated afresh from ``a`` at every servo step), and stops at the one
        that ends the episode. Returns the five values of the step (the reward and its terms the means of the
        core's over the ``servo_steps`` servo periods, those not taken adding nothing), then the base command and
        residual torque of the last servo step taken; the base controller has not yet seen the last observation.
        """
        core, steps = self.core, self.servo_steps
        task = core.task[0]
        totals = None
        for s in range(steps):
            if s > 0:  # the previous servo step's observation: the base's next command, the bank's angles
                self.base.advance(0, core.obs[0])
            r = self.base.residual_torque(a)
            base = self.base.base[0].copy()
            # InvalidActionError before anything moves (the command is finite: the residual was checked)
            core.step(self.base.output(0, base.astype(np.float64) + self.residual_scale * r))
            values = task[T_REWARD:T_R_TERM + 1]
            totals = values.copy() if totals is None else totals + values
            if task[T_TERMINATED] != 0.0 or task[T_TRUNCATED] != 0.0:
                break
        terminated, truncated = bool(task[T_TERMINATED] != 0.0), bool(task[T_TRUNCATED] != 0.0)
        means = totals / steps
        info = self._info()
        if terminated or truncated:
            self._needs_reset = True
            info["episode_metrics"] = core.episode_metrics(0)
        if steps > 1 and self.info_level == "full":
            info["reward_terms"] = dict(zip(REWARD_TERMS, means[1:].tolist(), strict=True))
        return core.obs[0].copy(), float(means[0]), terminated, truncated, info, base, r

    def _decide_bias(self, u: float, terminated: bool) -> tuple[float, float]:
        """Apply the bias decision ``u`` from the period that has just begun; the heating term and its end charge."""
        core, decision = self.core, self.bias
        task = core.task[0]
        k = int(task[T_STEP])
        schedule = task[T_SCHED:T_SCHED + SCHEDULE_SIZE]  # a view: the env's own bias schedule
        bias_now = float(task[T_BIAS])
        changed = decision.decide(u, schedule, bias_now, k)
        self.base.follow_bias(0, bias_now, schedule if changed else None)
        heating = decision.heating((float(core.info[0, I_T_NUT]), float(core.info[0, I_T_HB])))
        end = decision.termination(int(task[T_EPISODE] - task[T_STEP]) // self.servo_steps) if terminated else 0.0
        return heating, end


class DDHLSResidualEnvV1(DDHLSResidualEnv):
    """``ddhls_gym/DDHLSResidual-v1`` (deprecated): the residual env on ``DDHLS-v1``'s plant, suites and keys."""

    version = 1


class DDHLSResidualEnvV3(DDHLSResidualEnv):
    r"""``ddhls_gym/DDHLSResidual-v3``: the residual agent at the control period, AACA inside at the servo period.

    ## Description
    The plant, tasks and episode end of ``ddhls_gym/DDHLS-v3`` (the v3 plant: a 250 µs servo period inside
    the 1 ms control period; ``DDHLSEnvV3``). One ``step(action)`` is one control period, the agent's, made of
    ``servo_steps`` = control period / servo period (4) servo steps. Each servo step runs AACA (built as
    ``evaluate`` builds it, at the servo period) on the newest observation, adds the scaled residual held from
    the agent's action, ``a = clip(a_base + residual_scale · r, −1, 1)``, and steps the plant one servo
    period; the agent's observation is built after the last one. A zero residual is AACA on ``DDHLS-v3``, bit for
    bit.

    The harmonic residuals (``residual_action="harmonic"``, ``"harmonic_adaptation"``, ``"harmonic_phased"``)
    evaluate their law at every servo step from the held action, as a servo-rate canceller would: the
    amplitudes' low-pass, the adaptation and the encoder angle carried forward (to the middle of the servo
    period in which the torque acts) step at the servo period, so the torque follows the shaft angle within the
    agent's period instead of holding one value for it. The error memory and the harmonic errors filter
    every servo sample (their time constants are in seconds, unchanged).

    ## Action Space, Observation Space
    As ``DDHLSResidual-v2``. Entries 21–22 are the command applied in the last servo step, 23–24 AACA's command
    for the next servo step, 25–26 the residual torque of the last servo step; the ``DDHLS-v2`` entries are
    the core's after the last servo step (speed errors over one servo period, preview 1–5 servo periods ahead).

    ## Rewards
    The mean over the agent step's ``servo_steps`` servo steps of ``DDHLS-v3``'s reward (``info["reward_terms"]``
    holds the mean of each of its terms), plus the residual-smoothness term ``−w |r − r_prev|²`` once per agent
    step, on the residual torques of the last servo steps of this and the previous agent step; with one servo
    step per control period these are ``DDHLSResidual-v2``'s numbers. A servo step that ends the episode ends
    the agent step there: the servo steps not taken add nothing, and the core's termination charge
    (its worst step reward for every servo period left, the rest of this agent step included) enters the
    mean like the other terms; the smoothness term's charge counts the agent steps left.

    ## Starting State, Episode End, Arguments
    As ``DDHLSResidual-v2``; ``base_warmup_s`` counts agent steps. An episode must last a whole number of agent
    steps: an ``episode_s``, ``task`` or ``reference`` (also as a reset option) whose servo periods are not a
    multiple of ``servo_steps`` raises ``ConfigError`` naming it. ``info["base_action"]`` and
    ``info["residual_action"]`` are AACA's command and the residual torque of the last servo step taken;
    ``info["episode_metrics"]`` comes from the core, over every servo sample (``steps`` counts servo periods).

    ## Version History
    - v3: the base env is ``DDHLS-v3`` and the servo loop above; v2 stays the default of ``evaluate`` and
      ``compare``.
    """

    version = 3

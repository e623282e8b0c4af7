"""The DDHLS plant: a batch of N independent plants advanced by one numba kernel.

``Plant`` is the public object. It owns float64 arrays (``state``, ``inputs``,
``outputs``) laid out as in :mod:`ddhls_gym.physics.layout`, validates what it
is given, and calls :func:`ddhls_gym.physics.kernel.step_batch`. A single plant
is simply ``Plant(params, n=1)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from ddhls_gym.errors import ConfigError, PlantInputError
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.compliant import step_batch_compliant
from ddhls_gym.physics.friction import dwell_factor, lugre_steady_state_z, steady_contact_age, stribeck_level
from ddhls_gym.physics.kernel import _quantize, step_batch
from ddhls_gym.physics.params import LuGreParams, PlantParams
from ddhls_gym.physics.viscosity import viscosity

__all__ = ["Plant"]

FloatArray = NDArray[np.float64]
#: Starts kept by a plant batch (see ``Plant.reset_one``); the cache is cleared when it is full.
_START_CACHE_SIZE = 64


@njit(cache=True, _nrt=False)
def _first_non_finite(commands: np.ndarray) -> int:  # pragma: no cover - compiled
    """0, or 1 + the index of the first plant whose command is not finite."""
    for i in range(commands.shape[0]):
        if not (math.isfinite(commands[i, 0]) and math.isfinite(commands[i, 1])):
            return i + 1
    return 0


@njit(cache=True, _nrt=False)
def _push_command(queue: np.ndarray, new: np.ndarray) -> None:  # pragma: no cover - compiled
    """Drop each plant's oldest queued command and append ``new`` (oldest first)."""
    n, d = queue.shape[0], queue.shape[1]
    for i in range(n):
        for j in range(d - 1):
            queue[i, j, 0] = queue[i, j + 1, 0]
            queue[i, j, 1] = queue[i, j + 1, 1]
        queue[i, d - 1, 0] = new[i, 0]
        queue[i, d - 1, 1] = new[i, 1]


@njit(cache=True, _nrt=False)
def _place_start(k: int, state: np.ndarray, outputs: np.ndarray, queue: np.ndarray, inputs: np.ndarray,
                 start_state: np.ndarray, start_outputs: np.ndarray, start_queue: np.ndarray) -> None:
    # pragma: no cover - compiled
    """Copy a cached start into plant ``k``'s rows and zero its inputs (one call instead of four assignments)."""
    for j in range(start_state.shape[0]):
        state[k, j] = start_state[j]
    for j in range(start_outputs.shape[0]):
        outputs[k, j] = start_outputs[j]
    for j in range(start_queue.shape[0]):
        queue[k, j, 0] = start_queue[j, 0]
        queue[k, j, 1] = start_queue[j, 1]
    for j in range(inputs.shape[1]):
        inputs[k, j] = 0.0


class Plant:
    """N independent DDHLS plants stepped together.

    Parameters
    ----------
    params : PlantParams or sequence of PlantParams
        One parameter set shared by all plants, or one per plant (domain randomisation).
    n : int
        Number of plants (ignored when ``params`` is a sequence).
    drive_mode : {"dual", "single"}
        ``"dual"``: both motors drive (DDHLS). ``"single"``: the nut is locked and
        the screw alone feeds the table (conventional drive); the nut command is ignored.

    Notes
    -----
    Torque commands are normalised to each motor's peak torque; finite commands
    outside [-1, 1] saturate as a real drive does. Non-finite inputs raise
    :class:`~ddhls_gym.errors.PlantInputError` before any state changes.

    With ``integrator.computation_delay_periods = d > 0`` a command given at step k is applied
    during period k + d (a digital controller's computation and output delay): the plant keeps the
    d commands in flight in ``command_queue``, set at reset to those holding the start's torques.
    """

    def __init__(self, params: PlantParams | Sequence[PlantParams] | None = None, n: int = 1,
                 drive_mode: str = "dual") -> None:
        if params is None:
            params = PlantParams()
        plist = [params] * n if isinstance(params, PlantParams) else list(params)
        if not plist:
            raise ConfigError("params: need at least one plant")
        for k, prm in enumerate(plist):
            if not isinstance(prm, PlantParams):
                raise ConfigError(f"params[{k}]: expected PlantParams, got {type(prm).__name__}")
        dts = {prm.plant_period_s for prm in plist}
        if len(dts) != 1:
            raise ConfigError(f"integrator.control_period_s, drive.servo_period_s: all plants of a batch must share "
                              f"the plant step, got {sorted(dts)}")
        delays = {prm.integrator.computation_delay_periods for prm in plist}
        if len(delays) != 1:
            raise ConfigError(f"integrator.computation_delay_periods: all plants of a batch must share it, got "
                              f"{sorted(delays)}")
        models = {prm.drivetrain.model for prm in plist}
        if len(models) != 1:
            raise ConfigError(f"drivetrain.model: all plants of a batch must share it, got {sorted(models)}")
        self.n = len(plist)
        self.drive_mode = drive_mode
        self.params_list: list[PlantParams] = plist
        self.packed: FloatArray = np.stack([L.pack_params(prm, drive_mode) for prm in plist])
        #: ``"rigid"`` or ``"compliant"`` (docs/physics.md, section 12), shared by the batch
        self.drivetrain_model: str = models.pop()
        self.compliant = self.drivetrain_model == "compliant"
        self.packed_drivetrain: FloatArray = np.stack([L.pack_drivetrain(prm, drive_mode) for prm in plist])
        #: the plant's step [s]: the servo period, or the control period without one
        self.dt: float = plist[0].plant_period_s
        self.state: FloatArray = np.zeros((self.n, L.N_STATE))
        self.inputs: FloatArray = np.zeros((self.n, L.N_INPUT))
        self.outputs: FloatArray = np.zeros((self.n, L.N_OUTPUT))
        self.keys: NDArray[np.uint64] = np.zeros(self.n, dtype=np.uint64)
        self._commands = self.inputs[:, :2]
        self._force = self.inputs[:, L.U_FORCE]
        self._force_is_zero = True
        #: control periods between a command and its application (``integrator.computation_delay_periods``)
        self.delay: int = delays.pop()
        #: commands waiting to be applied, oldest first, shape (n, delay, 2)
        self.command_queue: FloatArray = np.zeros((self.n, self.delay, 2))
        self._pending: FloatArray = np.zeros((self.n, 2))
        # starts already computed: (id(params), ω_s, ω_n, x, T, steady) -> (params, state, outputs, queue rows)
        self._start_cache: dict[tuple, tuple[PlantParams, FloatArray, FloatArray, FloatArray]] = {}
        self.reset()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_commands"], state["_force"]  # views into ``inputs``, rebuilt on load
        state["_start_cache"] = {}  # keyed by object ids, which do not survive pickling
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._start_cache = {}
        self._commands = self.inputs[:, :2]
        self._force = self.inputs[:, L.U_FORCE]

    # ------------------------------------------------------------------ reset
    def reset(self, *, omega_screw: ArrayLike = 0.0, omega_nut: ArrayLike = 0.0, position_m: ArrayLike = 0.0,
              oil_temperature_c: ArrayLike | None = None, steady: bool = True,
              noise_key: ArrayLike | None = None) -> None:
        """Set every plant to a new initial state.

        Parameters
        ----------
        omega_screw, omega_nut : float or array of shape (n,)
            Initial shaft speeds [rad/s]. In ``single`` mode the nut speed is forced to 0.
        position_m : float or array
            Initial table position x [m].
        oil_temperature_c : float, array or None
            Initial temperature of every thermal node [°C]; ``None``: ambient.
        steady : bool
            Start in steady sliding: bristles at their steady offsets and motor
            torques balancing the friction at the initial speeds (no start-up transient).
        noise_key : int, array of uint64 or None
            Key of each plant's counter-based sensor noise; ``None``: plant index (0, 1, ...),
            so the plants of a batch get independent noise.
        """
        n = self.n
        ws = self._vec("omega_screw", omega_screw)
        wn = self._vec("omega_nut", omega_nut)
        x0 = self._vec("position_m", position_m)
        temps = None if oil_temperature_c is None else self._vec("oil_temperature_c", oil_temperature_c)
        keys = np.arange(n, dtype=np.uint64) if noise_key is None else np.broadcast_to(
            np.asarray(noise_key, dtype=np.uint64), (n,))
        for k in range(n):
            self.reset_one(k, omega_screw=float(ws[k]), omega_nut=float(wn[k]), position_m=float(x0[k]),
                           oil_temperature_c=None if temps is None else float(temps[k]), steady=steady,
                           noise_key=int(keys[k]))

    def reset_one(self, index: int, *, omega_screw: float = 0.0, omega_nut: float = 0.0, position_m: float = 0.0,
                  oil_temperature_c: float | None = None, steady: bool = True, noise_key: int | None = None,
                  params: PlantParams | None = None) -> None:
        """Reset plant ``index`` alone (optionally with new parameters); the others are untouched.

        Arguments as in :meth:`reset`, for one plant. New ``params`` must keep the batch's control period.
        """
        self._check_row(index, omega_screw, omega_nut, position_m, oil_temperature_c, params)
        k = int(index)
        hit = self._start_row(k, omega_screw, omega_nut, position_m, oil_temperature_c, steady, noise_key, params)
        if hit is not None:
            _place_start(k, self.state, self.outputs, self.command_queue, self.inputs, hit[1], hit[2], hit[3])

    def reset_rows(self, rows: Sequence[int], *, omega_screw: Sequence[float], omega_nut: Sequence[float],
                   position_m: Sequence[float], oil_temperature_c: Sequence[float | None], steady: bool = True,
                   noise_keys: Sequence[int | None], params: Sequence[PlantParams | None]) -> None:
        """:meth:`reset_one` of each plant in ``rows`` with the arguments at the same position of each sequence.

        A start is a function of the parameters, speeds, position, temperature and steadiness alone (the
        noise key only seeds later steps), so a start computed before is copied: plants that share one are
        set in one array assignment.
        """
        for j, index in enumerate(rows):  # every argument first: a bad one leaves every plant as it was
            self._check_row(index, omega_screw[j], omega_nut[j], position_m[j], oil_temperature_c[j], params[j])
        same_start: dict[int, tuple[tuple, list[int]]] = {}  # cached start -> (it, the plants to get it)
        for j, index in enumerate(rows):
            k = int(index)
            hit = self._start_row(k, omega_screw[j], omega_nut[j], position_m[j], oil_temperature_c[j], steady,
                                  noise_keys[j], params[j])
            if hit is not None:
                same_start.setdefault(id(hit), (hit, []))[1].append(k)
        for (_, state, outputs, queue), ks in same_start.values():
            if len(ks) == 1:
                _place_start(ks[0], self.state, self.outputs, self.command_queue, self.inputs, state, outputs, queue)
            else:
                self.state[ks], self.outputs[ks], self.command_queue[ks] = state, outputs, queue
                self.inputs[ks] = 0.0

    def _check_row(self, index: int, ws: float, wn: float, x0: float, temp: float | None,
                   params: PlantParams | None) -> None:
        """Raise `ConfigError` unless plant ``index`` can start with these arguments (nothing changes)."""
        if not 0 <= int(index) < self.n:
            raise ConfigError(f"index = {index}: must be in [0, {self.n})")
        if params is not None and params is not self.params_list[int(index)]:
            self._check_params(params)
        if not (math.isfinite(ws) and math.isfinite(wn) and math.isfinite(x0)
                and (temp is None or math.isfinite(temp))):
            for name, value in (("omega_screw", ws), ("omega_nut", wn), ("position_m", x0),
                                ("oil_temperature_c", temp)):
                if not math.isfinite(value):
                    raise ConfigError(f"{name} = {value!r}: must be finite")

    def _start_row(self, k: int, ws: float, wn: float, x0: float, temp: float | None, steady: bool,
                   noise_key: int | None, params: PlantParams | None) -> tuple | None:
        """Start plant ``k`` (checked arguments): computed into its rows, or the cached start to copy there.

        Returns None when the start was computed (and cached; the input row zeroed), else the cache entry
        ``(params, state, outputs, queue)`` whose rows the caller copies (and zeroes the input row). The
        noise key is set either way.
        """
        prm = params
        if prm is not None and prm is not self.params_list[k]:  # (the same object: packed already)
            self.params_list[k] = prm
            self.packed[k] = L.pack_params(prm, self.drive_mode)
            self.packed_drivetrain[k] = L.pack_drivetrain(prm, self.drive_mode)
        prm = self.params_list[k]
        ws, x0 = float(ws), float(x0)
        wn = 0.0 if self.drive_mode == "single" else float(wn)
        temp = prm.disturbances.ambient_temperature_c if temp is None else float(temp)
        key = (id(prm), ws, wn, x0, temp, bool(steady))
        hit = self._start_cache.get(key)
        if hit is None or hit[0] is not prm:
            self._start(k, prm, ws, wn, x0, temp, bool(steady))
            if len(self._start_cache) >= _START_CACHE_SIZE:
                self._start_cache.clear()
            self._start_cache[key] = (prm, self.state[k].copy(), self.outputs[k].copy(), self.command_queue[k].copy())
            self.inputs[k] = 0.0
            hit = None
        self.keys[k] = k if noise_key is None else noise_key  # (an int in [0, 2**64): stored exactly)
        return hit

    def _check_params(self, params: PlantParams) -> None:
        """Raise `ConfigError` unless ``params`` can join the batch (its control period and drive train)."""
        if not isinstance(params, PlantParams):
            raise ConfigError(f"params: expected PlantParams, got {type(params).__name__}")
        if params.plant_period_s != self.dt:
            raise ConfigError(f"integrator.control_period_s = {params.integrator.control_period_s}, "
                              f"drive.servo_period_s = {params.drive.servo_period_s}: the batch steps at {self.dt}")
        if params.drivetrain.model != self.drivetrain_model:
            raise ConfigError(f"drivetrain.model = {params.drivetrain.model!r}: the batch runs the "
                              f"{self.drivetrain_model!r} model")

    def _start(self, k: int, prm: PlantParams, ws: float, wn: float, position_m: float, temp: float,
               steady: bool) -> None:
        """Compute plant ``k``'s initial state, outputs and commands in flight (``reset_one``'s arguments)."""
        st = self.state[k]
        st[:] = 0.0
        st[L.S_OMEGA_N] = wn
        st[L.S_OMEGA_R] = ws - wn
        st[L.S_T_NUT:L.S_T_BN + 1] = temp
        st[L.S_T_MS] = st[L.S_T_MN] = temp if self.packed[k, L.P_MBF_S] or self.packed[k, L.P_MBF_N] else 0.0
        for lug, slot, vel in ((prm.screw_bearings, L.S_AGE_BS, ws), (prm.guide, L.S_AGE_G, prm.lead_ratio * (ws - wn)),
                               (prm.nut_rolling, L.S_AGE_BN, wn)):
            if lug.dwell_static_ratio != 1.0:  # contacts as aged by steady sliding, or by a long rest
                st[slot] = steady_contact_age(lug, vel)
        if steady:
            self._compute_steady(k, prm, ws, wn, temp)
            if self.compliant:  # the spring carries the guide's friction: k δ = F_guide
                st[L.S_DEFL] = st[L.S_F_G] / self.packed_drivetrain[k, L.D_K]
        growth = self.packed[k, L.P_GROWTH] * (temp - self.packed[k, L.P_GROWTH_T0])
        st[L.S_PHI] = (position_m + st[L.S_DEFL] - growth) / prm.lead_ratio
        self._set_cogging_memory(k)
        self.outputs[k] = 0.0
        # the commands in flight at the start: those that hold the start's (steady) torques
        self.command_queue[k, :, 0] = st[L.S_TM_S] / prm.screw_motor.peak_torque_n_m
        self.command_queue[k, :, 1] = st[L.S_TM_N] / prm.nut_motor.peak_torque_n_m
        self._measure_initial(k)

    def _compute_steady(self, k: int, prm: PlantParams, ws: float, wn: float, temp: float) -> None:
        st = self.state[k]
        p = prm.lead_ratio
        v = p * (ws - wn)
        comps: list[tuple[str, LuGreParams, float, float, int, int, int]] = [
            ("screw_bearings", prm.screw_bearings, ws, 0.0, L.S_Z_BS, L.S_F_BS, L.S_AGE_BS),
            ("guide", prm.guide, v, prm.transmission.table_mass_kg * L.GRAVITY
             + prm.disturbances.extra_normal_load_n, L.S_Z_G, L.S_F_G, L.S_AGE_G),
            ("nut_rolling", prm.nut_rolling, wn, 0.0, L.S_Z_BN, L.S_F_BN, L.S_AGE_BN),
        ]
        forces = {}
        for name, lug, vel, load, iz, iff, iage in comps:
            if name == "nut_rolling" and self.drive_mode == "single":
                continue
            if lug.dwell_static_ratio != 1.0:
                z = lugre_steady_state_z(lug, vel, temp, load, dwell_factor(lug, st[iage]))
            else:
                z = lugre_steady_state_z(lug, vel, temp, load)
            force = lug.sigma0 * z + lug.sigma2 * math.exp(-lug.viscous_temperature_coefficient
                                                           * (temp - lug.reference_temperature_c)) * vel
            st[iz], st[iff] = z, force
            forces[name] = force
        for motor, lug, vel, iz, iff in (("screw_motor", prm.screw_motor_bearings, ws, L.S_Z_MS, L.S_F_MS),
                                         ("nut_motor", prm.nut_motor_bearings, wn, L.S_Z_MN, L.S_F_MN)):
            if getattr(prm, motor).bearing_friction and (motor == "screw_motor" or self.drive_mode == "dual"):
                z = lugre_steady_state_z(lug, vel, temp, 0.0)
                st[iz] = z
                st[iff] = lug.sigma0 * z + lug.sigma2 * math.exp(-lug.viscous_temperature_coefficient
                                                                  * (temp - lug.reference_temperature_c)) * vel
        c = prm.viscous_coefficients(temp)
        t_film = c["thread_film"] * (ws - wn)
        st[L.S_TM_S] = forces["screw_bearings"] + t_film + p * forces["guide"] + st[L.S_F_MS]
        if self.drive_mode == "dual":
            st[L.S_TM_N] = c["nut_bearings"] * wn + forces["nut_rolling"] - t_film - p * forces["guide"] \
                + st[L.S_F_MN]
        for idx, motor in ((L.S_TM_S, prm.screw_motor), (L.S_TM_N, prm.nut_motor)):
            if abs(st[idx]) > motor.peak_torque_n_m:
                raise ConfigError(f"steady start needs {st[idx]:.3g} N·m, above the motor's peak torque "
                                  f"{motor.peak_torque_n_m} N·m")

    def _set_cogging_memory(self, k: int) -> None:
        """Cogging phase and cogging + ripple torque at the initial angles (the integrator's memory)."""
        st, pk = self.state[k], self.packed[k]
        for off, idx_tm, idx_cog, idx_sin, idx_cos, theta in (
                (L.P_MOTOR_S, L.S_TM_S, L.S_COG_S, L.S_SIN_S, L.S_COS_S, st[L.S_THETA_N] + st[L.S_PHI]),
                (L.P_MOTOR_N, L.S_TM_N, L.S_COG_N, L.S_SIN_N, L.S_COS_N, st[L.S_THETA_N])):
            psi = pk[off + L.M_COG_K] * theta + pk[off + L.M_COG_PH]
            s = math.sin(psi)
            st[idx_sin], st[idx_cos] = s, math.cos(psi)
            rip = s
            if pk[off + L.M_RIP_K] != 0.0:  # the ripple at its own harmonic
                psi_r = pk[off + L.M_RIP_K] * theta + pk[off + L.M_RIP_PH]
                rip = math.sin(psi_r)
                slot = L.S_RSIN_S if off == L.P_MOTOR_S else L.S_RSIN_N
                st[slot], st[slot + 1] = rip, math.cos(psi_r)
            st[idx_cog] = st[idx_tm] * pk[off + L.M_RIP] * rip + pk[off + L.M_COG_A] * s
        if self.drive_mode == "single":
            st[L.S_COG_N] = 0.0

    def _measure_initial(self, k: int) -> None:
        st, out, pk = self.state[k], self.outputs[k], self.packed[k]

        th_n = st[L.S_THETA_N]
        enc, grat, temp = (pk[L.P_ENC_Q], pk[L.P_INV_ENC_Q]), (pk[L.P_GRAT_Q], pk[L.P_INV_GRAT_Q]), \
            (pk[L.P_TEMP_Q], pk[L.P_INV_TEMP_Q])
        out[L.O_ENC_S] = _quantize(th_n + st[L.S_PHI], *enc)
        out[L.O_ENC_N] = _quantize(th_n, *enc)
        x = (pk[L.P_LEAD] * st[L.S_PHI] - st[L.S_DEFL]) + pk[L.P_GROWTH] * (st[L.S_T_NUT] - pk[L.P_GROWTH_T0])
        out[L.O_GRATING] = _quantize(x, *grat)
        out[L.O_TEMP_NUT] = _quantize(st[L.S_T_NUT], *temp)
        out[L.O_TEMP_HB] = _quantize(st[L.S_T_HB], *temp)
        out[L.O_TORQUE_S] = st[L.S_TM_S]
        out[L.O_TORQUE_N] = st[L.S_TM_N]
        out[L.O_T_AMB] = pk[L.P_TAMB0]
        # what a step reports, at the start: applied torques and the films' viscosity (outputs feed no dynamics)
        out[L.O_TAU_S], out[L.O_TAU_N] = st[L.S_TM_S], st[L.S_TM_N]
        oil = self.params_list[k].oil
        out[L.O_MU_NUT], out[L.O_MU_HB] = float(viscosity(oil, st[L.S_T_NUT])), float(viscosity(oil, st[L.S_T_HB]))

    def _vec(self, name: str, value: ArrayLike) -> FloatArray:
        try:
            arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (self.n,)).copy()
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"{name}: expected a number or an array of shape ({self.n},), got {value!r}") from exc
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"{name} = {value!r}: must be finite")
        return arr

    # ------------------------------------------------------------------ step
    def step(self, commands: ArrayLike, table_force_n: ArrayLike | None = None) -> FloatArray:
        """Advance every plant one control period.

        Parameters
        ----------
        commands : array of shape (n, 2), or (2,) when n == 1
            Normalised torque commands ``[screw, nut]``; finite values outside [-1, 1] saturate.
        table_force_n : float or array of shape (n,), optional
            External axial force on the table along +x [N] (a cutting force opposing a
            positive feed is negative); ``None`` means no force.

        Returns
        -------
        ndarray of shape (n, N_OUTPUT)
            The outputs row of each plant (sensor readings and diagnostics), a view
            overwritten by the next step.
        """
        u = self.inputs
        target = self._pending if self.delay else self._commands
        try:
            target[...] = commands
        except (ValueError, TypeError) as exc:
            raise PlantInputError(f"commands: expected shape ({self.n}, 2) of numbers, got "
                                  f"{np.shape(commands)}") from exc
        if self.delay:  # the new command is checked before the queue moves (a bad one loses nothing)
            bad = _first_non_finite(self._pending)
            if bad:
                raise PlantInputError(f"plant {bad - 1}: non-finite command {self._pending[bad - 1].tolist()}; "
                                      "no plant was stepped")
            self._commands[...] = self.command_queue[:, 0]
        if table_force_n is not None or not self._force_is_zero:
            try:
                self._force[...] = 0.0 if table_force_n is None else table_force_n
            except (ValueError, TypeError) as exc:
                raise PlantInputError(f"table_force_n: expected a number or shape ({self.n},)") from exc
            self._force_is_zero = table_force_n is None
        if self.compliant:
            code = step_batch_compliant(self.state, self.packed, self.packed_drivetrain, u, self.keys, self.outputs)
        else:
            code = step_batch(self.state, self.packed, u, self.keys, self.outputs)
        if code:
            bad = dict(zip(L.INPUT_NAMES, u[code - 1].tolist(), strict=True))
            raise PlantInputError(f"plant {code - 1}: non-finite input {bad}; no plant was stepped")
        if self.delay:  # the oldest command was applied: the new one joins the queue
            _push_command(self.command_queue, self._pending)
        return self.outputs

    # ------------------------------------------------------------------ views
    @property
    def time_s(self) -> FloatArray:
        """Simulated time of each plant [s] (integer step count × dt)."""
        return self.state[:, L.S_STEP] * self.dt

    @property
    def table_position_m(self) -> FloatArray:
        """True table position x = p (θ_s − θ_n) − δ + α L (T_screw − T_ref) [m].

        δ, the axial deflection, is 0 when rigid; the growth term is 0 unless ``drivetrain.thermal_growth``
        (the screw at the thread film's oil temperature).
        """
        st, pk = self.state, self.packed
        return (pk[:, L.P_LEAD] * st[:, L.S_PHI] - st[:, L.S_DEFL]) + pk[:, L.P_GROWTH] * (
            st[:, L.S_T_NUT] - pk[:, L.P_GROWTH_T0])

    @property
    def table_velocity_m_s(self) -> FloatArray:
        """True table velocity p ω_r − dδ/dt [m/s]."""
        return self.packed[:, L.P_LEAD] * self.state[:, L.S_OMEGA_R] - self.state[:, L.S_DEFL_RATE]

    @property
    def screw_speed_rad_s(self) -> FloatArray:
        """True screw speed ω_s [rad/s]."""
        return self.state[:, L.S_OMEGA_N] + self.state[:, L.S_OMEGA_R]

    @property
    def nut_speed_rad_s(self) -> FloatArray:
        """True nut speed ω_n [rad/s]."""
        return self.state[:, L.S_OMEGA_N].copy()

    def bristle_bounds(self) -> FloatArray:
        """Upper bound of |z| for each LuGre component at the current temperatures, loads and contact ages, (n, 3)."""
        out = np.empty((self.n, 3))
        for k, prm in enumerate(self.params_list):
            loads = (abs(self.inputs[k, L.U_FORCE]), self.packed[k, L.P_NORMAL_LOAD], 0.0)
            temps = self.state[k, [L.S_T_BS, L.S_T_G, L.S_T_BN]]
            ages = self.state[k, [L.S_AGE_BS, L.S_AGE_G, L.S_AGE_BN]]
            for j, lug in enumerate((prm.screw_bearings, prm.guide, prm.nut_rolling)):
                factor = dwell_factor(lug, ages[j]) if lug.dwell_static_ratio != 1.0 else 1.0
                out[k, j] = stribeck_level(lug, 0.0, temps[j], loads[j], factor) / lug.sigma0
        return out

"""Array layouts shared by the kernel, the reference model and the Python wrapper.

The plant state, its inputs, its outputs and its (derived, packed) parameters
are flat float64 rows, one per plant, indexed by the integer constants below.
Numba treats these module-level integers as compile-time constants.

State row (``S_*``)
    ``theta_n`` nut angle [rad]; ``phi = θ_s − θ_n`` relative angle [rad]
    (table position ``x = p φ``, kept as its own state so nanometres never come
    from the difference of two large angles); ``omega_n`` [rad/s];
    ``omega_r = ω_s − ω_n`` [rad/s]; bristle states ``z_*`` of the three LuGre
    components; lagged motor torques [N·m]; six lumped temperatures [°C]; the
    mean friction of each LuGre component over the last sub-step (integrator
    memory, also reported); the cogging/ripple torque of each motor over the last
    sub-step (integrator memory); the step counter (time = steps × dt); and the
    sine and cosine of each motor's cogging phase ``k θ + φ₀``, carried by exact
    rotation from step to step (set from the angles at reset); with the compliant drive
    train, the axial deflection ``δ = p φ − x`` [m] and its rate [m/s] (the table is then at
    ``x = p φ − δ``); with rising static friction, the contact age θ [s] of each rolling component.

Drive-train row (``D_*``, compliant model only)
    The exact sub-step propagators of :mod:`ddhls_gym.physics.drivetrain`, row-major:
    ``r⁺ = Φ r + Γ u`` for ``r = (δ, ω_n, ω_r, δ̇)`` and ``u = (Q_s, Q_n, Q_x)``, the angle
    increments ``(Δθ_n, Δφ) = P_r r + P_u u``, and the spring's stiffness and damper.
"""

from __future__ import annotations

import math

import numpy as np

from ddhls_gym.physics.params import LuGreParams, MotorParams, PlantParams

# ----------------------------------------------------------------------------- state
(S_THETA_N, S_PHI, S_OMEGA_N, S_OMEGA_R, S_Z_BS, S_Z_G, S_Z_BN, S_TM_S, S_TM_N,
 S_T_NUT, S_T_HB, S_T_IN, S_T_BS, S_T_G, S_T_BN, S_F_BS, S_F_G, S_F_BN, S_COG_S, S_COG_N, S_STEP,
 S_SIN_S, S_COS_S, S_SIN_N, S_COS_N, S_DEFL, S_DEFL_RATE, S_AGE_BS, S_AGE_G, S_AGE_BN,
 S_RSIN_S, S_RCOS_S, S_RSIN_N, S_RCOS_N, S_Z_MS, S_Z_MN, S_F_MS, S_F_MN, S_T_MS, S_T_MN) = range(40)
#: Slots of the plant without the optional mechanisms; the compliant drive train adds the axial deflection and
#: its rate, rising static friction the contact age of each rolling component, a ripple at its own harmonic
#: the sine and cosine of its phase, the motors' bearing friction its bristle state, mean friction and node
#: temperature (all 0 when off).
N_RIGID_STATE = 25
N_STATE = 40
STATE_NAMES = ("theta_n", "phi", "omega_n", "omega_r", "z_screw_bearings", "z_guide", "z_nut_rolling",
               "torque_screw", "torque_nut", "temp_thread_film", "temp_nut_bearings", "temp_supply",
               "temp_screw_bearings", "temp_guide", "temp_nut_rolling", "friction_screw_bearings",
               "friction_guide", "friction_nut_rolling", "cogging_screw", "cogging_nut", "step",
               "cogging_phase_sin_screw", "cogging_phase_cos_screw", "cogging_phase_sin_nut", "cogging_phase_cos_nut",
               "deflection_m", "deflection_rate_m_s", "contact_age_screw_bearings_s", "contact_age_guide_s",
               "contact_age_nut_rolling_s", "ripple_phase_sin_screw", "ripple_phase_cos_screw",
               "ripple_phase_sin_nut", "ripple_phase_cos_nut", "z_screw_motor_bearings", "z_nut_motor_bearings",
               "friction_screw_motor_bearings", "friction_nut_motor_bearings", "temp_screw_motor_bearings",
               "temp_nut_motor_bearings")

# ----------------------------------------------------------------------------- inputs
(U_SCREW, U_NUT, U_FORCE) = range(3)
N_INPUT = 3
INPUT_NAMES = ("command_screw", "command_nut", "table_force_n")

# ----------------------------------------------------------------------------- outputs
(O_ENC_S, O_ENC_N, O_GRATING, O_TEMP_NUT, O_TEMP_HB, O_TORQUE_S, O_TORQUE_N,
 O_TAU_S, O_TAU_N, O_F_BS, O_F_G, O_F_BN, O_F_NUT, O_F_HB,
 O_P_BS, O_P_G, O_P_BN, O_P_NUT, O_P_HB, O_MU_NUT, O_MU_HB, O_W_MOTOR, O_W_EXT, O_T_AMB,
 O_F_MS, O_F_MN, O_P_MS, O_P_MN) = range(28)
N_OUTPUT = 28
#: Outputs of the plant without the motors' bearing friction (its four are 0 when off).
N_RIGID_OUTPUT = 24
OUTPUT_NAMES = ("encoder_screw_rad", "encoder_nut_rad", "grating_m", "temp_thread_film_meas_c",
                "temp_nut_bearings_meas_c", "torque_screw_meas_n_m", "torque_nut_meas_n_m",
                "motor_torque_screw_n_m", "motor_torque_nut_n_m", "friction_screw_bearings_n_m",
                "friction_guide_n", "friction_nut_rolling_n_m", "friction_thread_film_n_m",
                "friction_nut_bearings_n_m", "power_screw_bearings_w", "power_guide_w", "power_nut_rolling_w",
                "power_thread_film_w", "power_nut_bearings_w", "viscosity_thread_film_pa_s",
                "viscosity_nut_bearings_pa_s", "motor_work_j", "external_work_j", "ambient_temperature_c",
                "friction_screw_motor_bearings_n_m", "friction_nut_motor_bearings_n_m",
                "power_screw_motor_bearings_w", "power_nut_motor_bearings_w")

# ----------------------------------------------------------------------------- packed params
(P_LEAD, P_A_NS, P_A_NN, P_A_RS, P_A_RN, P_SINGLE_INV, P_DUAL, P_H, P_NSUB, P_DT, P_MASS) = range(11)
# motor blocks: offset + M_*
(M_TPEAK, M_LAG_E, M_LAG_M, M_COG_A, M_COG_K, M_COG_PH, M_RIP, M_TRES, M_INV_TRES, M_DEADB, M_INV_DEADB,
 M_RIP_K, M_RIP_PH,
 # the drive's current loop (docs/physics.md §13): on-flag, analog input noise, electrical multiplier (pole
 # pairs), offset ripple amplitude and phase, gain-mismatch ripple factor and phase, current noise, noise channel
 M_CUR, M_ANOISE, M_POLES, M_OFF_A, M_OFF_PH, M_GAIN_A, M_GAIN_PH, M_CNOISE, M_CHANNEL) = range(22)
N_MOTOR = 22
P_MOTOR_S = 11
P_MOTOR_N = P_MOTOR_S + N_MOTOR
# LuGre blocks: offset + L_*
(L_SIG0, L_SIG1, L_SIG2, L_FC, L_FS, L_VS, L_DELTA, L_KAPPA, L_LAMG, L_T0, L_NPRE, L_N0, L_CAP, L_COND,
 L_INV_VS, L_INV_LOAD, L_INV_CAP, L_DT_CAP, L_DW_R1, L_DW_GAMMA, L_INV_DC) = range(21)
N_LUGRE = 21
P_LUGRE_BS = P_MOTOR_N + N_MOTOR
P_LUGRE_G = P_LUGRE_BS + N_LUGRE
P_LUGRE_BN = P_LUGRE_G + N_LUGRE
_B = P_LUGRE_BN + N_LUGRE
(P_G_NUT, P_G_HB, P_Q_NUT, P_Q_HB, P_CAP_NUT, P_COND_NUT, P_ETA_NUT, P_CAP_HB, P_COND_HB, P_ETA_HB,
 P_LAW, P_MU_REF, P_T_REF, P_LAMBDA, P_WA, P_WB, P_RHO, P_CP,
 P_PS, P_CAP_RES, P_COND_RES, P_PUMP,
 P_ENC_Q, P_ENC_NOISE, P_GRAT_Q, P_GRAT_NOISE, P_TEMP_Q, P_TEMP_NOISE, P_TORQUE_NOISE,
 P_TAMB0, P_TAMB_DRIFT, P_VIB_A, P_VIB_W, P_NORMAL_LOAD,
 # reciprocals, so that the kernel multiplies where it would divide
 P_INV_DT, P_INV_NSUB, P_INV_CAP_NUT, P_DT_CAP_NUT, P_INV_CAP_HB, P_DT_CAP_HB, P_DT_CAP_RES,
 P_INV_ENC_Q, P_INV_GRAT_Q, P_INV_TEMP_Q,
 # thermal loop: capillary flow, chiller, screw growth (all off: 0)
 P_CAPILLARY, P_MU_FLOW_REF, P_CHILL, P_CHILL_SET, P_CHILL_CAP, P_CHILL_RATE, P_GROWTH, P_GROWTH_T0,
 # rising static friction in any rolling component (0: off)
 P_DWELL,
 # the motors' own bearing friction (0: off), then its two LuGre blocks
 P_MBF_S, P_MBF_N) = range(_B, _B + 55)
P_LUGRE_MS = _B + 55
P_LUGRE_MN = P_LUGRE_MS + N_LUGRE
N_PARAM = P_LUGRE_MN + N_LUGRE

# ----------------------------------------------------------------------------- drive-train row
D_PHI, D_GAM, D_POS_R, D_POS_U, D_K, D_C = 0, 16, 28, 36, 42, 43
N_DRIVETRAIN = 44

DRIVE_MODES = ("dual", "single")
#: First noise channel of each motor's drive (screw, nut): the analog input noise on it, the current noise on the
#: next (the sensors use channels 0–6).
CURRENT_CHANNELS = (7, 9)
GRAVITY = 9.80665


def _pack_motor(row: np.ndarray, off: int, m: MotorParams, h: float, resolution: float, analog_noise: float,
                channel: int) -> None:
    tau = m.current_loop_time_constant_s
    e = math.exp(-h / tau)
    row[off + M_TPEAK] = m.peak_torque_n_m
    row[off + M_LAG_E] = e
    row[off + M_LAG_M] = (1.0 - e) * tau / h
    row[off + M_COG_A] = m.cogging_amplitude_n_m
    row[off + M_COG_K] = float(m.cogging_periods_per_rev)
    row[off + M_COG_PH] = m.cogging_phase_rad
    row[off + M_RIP] = m.ripple_fraction
    if m.pole_pairs > 0:  # the ripple at its own (electrical) harmonic
        row[off + M_RIP_K] = float(m.pole_pairs * m.ripple_electrical_harmonic)
        row[off + M_RIP_PH] = m.ripple_phase_rad
    if resolution > 0.0:
        row[off + M_TRES], row[off + M_INV_TRES] = resolution, 1.0 / resolution
    if m.dead_band_n_m > 0.0:
        row[off + M_DEADB], row[off + M_INV_DEADB] = m.dead_band_n_m, 1.0 / m.dead_band_n_m
    if analog_noise > 0.0 or m.current_offset_fraction > 0.0 or m.current_gain_mismatch > 0.0 \
            or m.current_noise_n_m > 0.0:
        row[off + M_CUR] = 1.0
        row[off + M_ANOISE] = analog_noise
        row[off + M_POLES] = float(m.pole_pairs)
        row[off + M_OFF_A] = m.current_offset_fraction * m.rated_torque_n_m
        row[off + M_OFF_PH] = m.current_offset_phase_rad
        row[off + M_GAIN_A] = m.current_gain_mismatch / math.sqrt(3.0)
        row[off + M_GAIN_PH] = m.current_gain_phase_rad
        row[off + M_CNOISE] = m.current_noise_n_m
        row[off + M_CHANNEL] = float(channel)


def _pack_lugre(row: np.ndarray, off: int, lg: LuGreParams, dt: float) -> None:
    row[off + L_SIG0] = lg.sigma0
    row[off + L_SIG1] = lg.sigma1
    row[off + L_SIG2] = lg.sigma2
    row[off + L_FC] = lg.coulomb
    row[off + L_FS] = lg.static
    row[off + L_VS] = lg.stribeck_velocity
    row[off + L_DELTA] = lg.stribeck_exponent
    row[off + L_KAPPA] = lg.temperature_coefficient
    row[off + L_LAMG] = lg.viscous_temperature_coefficient
    row[off + L_T0] = lg.reference_temperature_c
    row[off + L_NPRE] = lg.preload_n
    row[off + L_N0] = lg.nominal_load_n
    row[off + L_CAP] = lg.heat_capacity_j_k
    row[off + L_COND] = lg.conductance_w_k
    row[off + L_INV_VS] = 1.0 / lg.stribeck_velocity
    row[off + L_INV_LOAD] = 1.0 / (lg.nominal_load_n + lg.preload_n)
    row[off + L_INV_CAP] = 1.0 / lg.heat_capacity_j_k
    row[off + L_DT_CAP] = dt / lg.heat_capacity_j_k
    if lg.dwell_static_ratio != 1.0:  # rising static friction (0: off)
        row[off + L_DW_R1] = lg.dwell_static_ratio - 1.0
        row[off + L_DW_GAMMA] = lg.dwell_time_constant_s
        row[off + L_INV_DC] = 1.0 / lg.memory_distance()


#: Smallest admissible ``det M / (M₀₀ M₁₁)`` of the shafts' mass matrix M (1 for uncoupled shafts): below it the
#: inverse carries fewer than four significant digits of the shafts' own inertias.
MIN_MASS_MATRIX_RATIO = 1e-12
_MASS_KEYS = ("transmission.screw_inertia_kg_m2", "transmission.nut_inertia_kg_m2", "transmission.table_mass_kg",
              "transmission.lead_m")


def _inverse_mass(mass: np.ndarray, params: PlantParams) -> np.ndarray:
    """The inverse of the shafts' 2×2 mass matrix; `ConfigError` naming the transmission keys if it is singular.

    The admissible ranges of the inertias, mass and lead keep the matrix well conditioned; this is the
    check for whatever still makes it (numerically) singular.
    """
    from ddhls_gym.errors import ConfigError

    diagonal = float(mass[0, 0] * mass[1, 1])
    det = diagonal - float(mass[0, 1] * mass[1, 0])
    ok = math.isfinite(det) and diagonal > 0.0 and det > MIN_MASS_MATRIX_RATIO * diagonal
    inv = None
    if ok:
        try:
            inv = np.linalg.inv(mass)
        except np.linalg.LinAlgError:
            inv = None
    if inv is None or not np.all(np.isfinite(inv)):
        tr = params.transmission
        values = ", ".join(f"{k} = {getattr(tr, k.partition('.')[2])!r}" for k in _MASS_KEYS)
        raise ConfigError(f"{values}: the shafts' mass matrix [[J_s + m p², −m p²], [−m p², J_n + m p²]] is "
                          f"singular (det/(M00 M11) = {det / diagonal if diagonal else 0.0:.3g} < "
                          f"{MIN_MASS_MATRIX_RATIO:g}); the inertias must not vanish beside the reflected mass m p²")
    return inv


def pack_params(params: PlantParams, drive_mode: str = "dual") -> np.ndarray:
    """Pack ``params`` into the kernel's flat float64 row (derived constants precomputed)."""
    from ddhls_gym.errors import ConfigError
    from ddhls_gym.physics.viscosity import VISCOSITY_LAWS

    if drive_mode not in DRIVE_MODES:
        raise ConfigError(f"drive_mode = {drive_mode!r}: must be one of {list(DRIVE_MODES)}")
    row = np.zeros(N_PARAM)
    tr = params.transmission
    p = params.lead_ratio
    js, jn, m = tr.screw_inertia_kg_m2, tr.nut_inertia_kg_m2, tr.table_mass_kg
    mp2 = m * p * p
    mass = np.array([[js + mp2, -mp2], [-mp2, jn + mp2]])
    inv = _inverse_mass(mass, params)
    dt = params.plant_period_s
    nsub = params.integrator.substeps
    h = dt / nsub
    row[P_LEAD] = p
    row[P_A_NS], row[P_A_NN] = inv[1, 0], inv[1, 1]
    row[P_A_RS], row[P_A_RN] = inv[0, 0] - inv[1, 0], inv[0, 1] - inv[1, 1]
    row[P_SINGLE_INV] = 1.0 / (js + mp2)
    row[P_DUAL] = 1.0 if drive_mode == "dual" else 0.0
    row[P_H], row[P_NSUB], row[P_DT], row[P_MASS] = h, float(nsub), dt, m
    _pack_motor(row, P_MOTOR_S, params.screw_motor, h, params.torque_resolution_n_m("screw_motor"),
                params.analog_noise_n_m("screw_motor"), CURRENT_CHANNELS[0])
    _pack_motor(row, P_MOTOR_N, params.nut_motor, h, params.torque_resolution_n_m("nut_motor"),
                params.analog_noise_n_m("nut_motor"), CURRENT_CHANNELS[1])
    _pack_lugre(row, P_LUGRE_BS, params.screw_bearings, dt)
    _pack_lugre(row, P_LUGRE_G, params.guide, dt)
    _pack_lugre(row, P_LUGRE_BN, params.nut_rolling, dt)
    tf, hb, oil, sup = params.thread_film, params.nut_bearings, params.oil, params.supply
    row[P_G_NUT] = tf.torque_coefficient_geometry()
    row[P_G_HB] = hb.torque_coefficient_geometry()
    row[P_Q_NUT], row[P_Q_HB] = tf.flow_m3_s, hb.flow_m3_s
    row[P_CAP_NUT], row[P_COND_NUT], row[P_ETA_NUT] = tf.heat_capacity_j_k, tf.conductance_w_k, \
        tf.throttle_heat_fraction
    row[P_CAP_HB], row[P_COND_HB], row[P_ETA_HB] = hb.heat_capacity_j_k, hb.conductance_w_k, \
        hb.throttle_heat_fraction
    row[P_LAW] = float(VISCOSITY_LAWS[oil.viscosity_law])
    row[P_MU_REF], row[P_T_REF], row[P_LAMBDA] = oil.reference_viscosity_pa_s, oil.reference_temperature_c, \
        oil.viscosity_temperature_coefficient
    row[P_WA], row[P_WB], row[P_RHO], row[P_CP] = oil.walther_a, oil.walther_b, oil.density_kg_m3, \
        oil.specific_heat_j_kg_k
    row[P_PS], row[P_CAP_RES], row[P_COND_RES], row[P_PUMP] = sup.pressure_pa, sup.reservoir_heat_capacity_j_k, \
        sup.reservoir_conductance_w_k, sup.pump_loss_w
    se = params.sensors
    row[P_ENC_Q] = 2.0 * math.pi / se.encoder_counts_per_rev
    row[P_ENC_NOISE], row[P_GRAT_Q], row[P_GRAT_NOISE] = se.encoder_noise_rad, se.grating_resolution_m, \
        se.grating_noise_m
    row[P_TEMP_Q], row[P_TEMP_NOISE], row[P_TORQUE_NOISE] = se.temperature_resolution_k, se.temperature_noise_k, \
        se.torque_noise_n_m
    di = params.disturbances
    row[P_TAMB0], row[P_TAMB_DRIFT] = di.ambient_temperature_c, di.ambient_drift_k_s
    row[P_VIB_A], row[P_VIB_W] = di.vibration_acceleration_m_s2, 2.0 * math.pi * di.vibration_frequency_hz
    row[P_NORMAL_LOAD] = m * GRAVITY + di.extra_normal_load_n
    row[P_INV_DT], row[P_INV_NSUB] = 1.0 / dt, 1.0 / nsub
    row[P_INV_CAP_NUT], row[P_DT_CAP_NUT] = 1.0 / tf.heat_capacity_j_k, dt / tf.heat_capacity_j_k
    row[P_INV_CAP_HB], row[P_DT_CAP_HB] = 1.0 / hb.heat_capacity_j_k, dt / hb.heat_capacity_j_k
    row[P_DT_CAP_RES] = dt / sup.reservoir_heat_capacity_j_k
    row[P_INV_ENC_Q], row[P_INV_GRAT_Q], row[P_INV_TEMP_Q] = 1.0 / row[P_ENC_Q], 1.0 / row[P_GRAT_Q], \
        1.0 / row[P_TEMP_Q]
    from ddhls_gym.physics.viscosity import viscosity

    if sup.flow_model == "capillary":  # the flow keys hold at the oil's reference temperature
        row[P_CAPILLARY], row[P_MU_FLOW_REF] = 1.0, viscosity(oil, oil.reference_temperature_c)
    if sup.chiller:
        row[P_CHILL], row[P_CHILL_SET], row[P_CHILL_CAP] = 1.0, sup.chiller_setpoint_c, sup.chiller_capacity_w
        row[P_CHILL_RATE] = dt / sup.chiller_time_constant_s
    if any(lg.dwell_static_ratio != 1.0 for lg in (params.screw_bearings, params.guide, params.nut_rolling)):
        row[P_DWELL] = 1.0
    _pack_lugre(row, P_LUGRE_MS, params.screw_motor_bearings, dt)
    _pack_lugre(row, P_LUGRE_MN, params.nut_motor_bearings, dt)
    row[P_MBF_S] = 1.0 if params.screw_motor.bearing_friction else 0.0
    row[P_MBF_N] = 1.0 if params.nut_motor.bearing_friction and drive_mode == "dual" else 0.0
    dtp = params.drivetrain
    if dtp.thermal_growth:
        row[P_GROWTH] = dtp.screw_expansion_coefficient_1_k * dtp.screw_free_length_m
        row[P_GROWTH_T0] = dtp.growth_reference_temperature_c
    return row


def pack_drivetrain(params: PlantParams, drive_mode: str = "dual") -> np.ndarray:
    """The drive-train row of ``params``: zeros for the rigid model, the exact propagators otherwise."""
    from ddhls_gym.physics.drivetrain import continuous_system, discretise, spring_and_damper

    row = np.zeros(N_DRIVETRAIN)
    if params.drivetrain.model == "rigid":
        return row
    h = params.plant_period_s / params.integrator.substeps
    mats = discretise(*continuous_system(params, drive_mode), h)
    row[D_PHI:D_PHI + 16] = mats.phi_r.ravel()
    row[D_GAM:D_GAM + 12] = mats.gam_r.ravel()
    row[D_POS_R:D_POS_R + 8] = mats.pos_r.ravel()
    row[D_POS_U:D_POS_U + 6] = mats.pos_u.ravel()
    row[D_K], row[D_C] = spring_and_damper(params)
    return row

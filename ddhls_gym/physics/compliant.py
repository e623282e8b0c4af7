"""The batched plant step with the compliant drive train (docs/physics.md, section 12).

The table is a separate mass on the axial spring chain; :mod:`ddhls_gym.physics.drivetrain` gives
the exact sub-step propagators of the linear inertia–spring–damper part, packed per plant. Per
sub-step of length h (torque commands held):

1. *Predictor*: the exact linear step with the previous sub-step's generalised forces gives the
   mean velocities over the sub-step (``Δangle / h``), second-order accurate.
2. *Bristles*: the exact LuGre update at those frozen mean velocities (the screw bearings at ω_s,
   the guide at the table speed ``p ω_r − δ̇``, the nut support at ω_n), as in the rigid kernel.
3. *Motors*: exact first-order current lag (mean torque), cogging and ripple at the mid-angle.
4. *Mechanics*: the exact linear step with the held forces ``u = (Q_s, Q_n, Q_x)`` (motor torque
   and cogging less friction and oil-film torques; the table force less the guide's friction).
   The work of each held force is its force times the exact displacement, so the energy ledger
   closes; the damper's dissipation is the remainder.
5. *Thermal nodes* and *sensors* as in the rigid kernel; the grating reads the table ``x = p φ − δ``,
   the encoders the motor angles.

The batch step runs plants of the common configuration in blocks vectorised across SIMD lanes
(:mod:`ddhls_gym.physics.lanes`) and every other plant by the scalar step below. Which path a plant
takes, and its numbers, depend only on that plant, so single, batched and threaded use agree bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ddhls_gym.physics.kernel import (
    _FM,
    _advance,
    _cogging,
    _cogging2,
    _command,
    _contact_age,
    _dwell_static,
    _film_coefficients,
    _lag,
    _lugre_constants,
    _lugre_factors,
    _motor_bearings_end,
    _renormalise,
    _table_force,
    _thermal_step,
    _write_outputs,
    first_bad_input,
    lugre_substep,
    table_with_growth,
)
from ddhls_gym.physics.lanes import LANES, Buffer, lane_eligible, run_block, stack_buffer
from ddhls_gym.physics.layout import (
    D_GAM,
    D_PHI,
    D_POS_R,
    D_POS_U,
    M_COG_A,
    M_COG_K,
    M_LAG_E,
    M_LAG_M,
    M_RIP,
    M_RIP_K,
    P_DT,
    P_DUAL,
    P_DWELL,
    P_H,
    P_LEAD,
    P_LUGRE_BN,
    P_LUGRE_BS,
    P_LUGRE_G,
    P_LUGRE_MN,
    P_LUGRE_MS,
    P_MASS,
    P_MBF_N,
    P_MBF_S,
    P_MOTOR_N,
    P_MOTOR_S,
    P_NORMAL_LOAD,
    P_NSUB,
    P_VIB_A,
    P_VIB_W,
    S_AGE_BN,
    S_AGE_BS,
    S_AGE_G,
    S_COG_N,
    S_COG_S,
    S_COS_N,
    S_COS_S,
    S_DEFL,
    S_DEFL_RATE,
    S_F_BN,
    S_F_BS,
    S_F_G,
    S_F_MN,
    S_F_MS,
    S_OMEGA_N,
    S_OMEGA_R,
    S_PHI,
    S_RCOS_N,
    S_RCOS_S,
    S_RSIN_N,
    S_RSIN_S,
    S_SIN_N,
    S_SIN_S,
    S_STEP,
    S_T_BN,
    S_T_BS,
    S_T_G,
    S_T_HB,
    S_T_MN,
    S_T_MS,
    S_T_NUT,
    S_THETA_N,
    S_TM_N,
    S_TM_S,
    S_Z_BN,
    S_Z_BS,
    S_Z_G,
    S_Z_MN,
    S_Z_MS,
    U_FORCE,
    U_NUT,
    U_SCREW,
)

__all__ = ["step_batch_compliant", "step_one_compliant", "step_range_compliant"]


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _row4(d: np.ndarray, off: int, r0: float, r1: float, r2: float, r3: float) -> float:  # pragma: no cover
    """One row of a 4-column matrix (row-major at ``off``) times ``r``."""
    return (d[off] * r0 + d[off + 1] * r1) + (d[off + 2] * r2 + d[off + 3] * r3)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _row3(d: np.ndarray, off: int, u0: float, u1: float, u2: float) -> float:  # pragma: no cover - compiled
    """One row of a 3-column matrix (row-major at ``off``) times ``u``."""
    return d[off] * u0 + d[off + 1] * u1 + d[off + 2] * u2


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _linear_step(d: np.ndarray, r0: float, r1: float, r2: float, r3: float, u0: float, u1: float, u2: float
                 ) -> tuple[float, float, float, float, float, float]:  # pragma: no cover - compiled
    """Exact sub-step of the linear part: the reduced state ``r⁺`` and the angle increments (Δθ_n, Δφ)."""
    n0 = _row4(d, D_PHI, r0, r1, r2, r3) + _row3(d, D_GAM, u0, u1, u2)
    n1 = _row4(d, D_PHI + 4, r0, r1, r2, r3) + _row3(d, D_GAM + 3, u0, u1, u2)
    n2 = _row4(d, D_PHI + 8, r0, r1, r2, r3) + _row3(d, D_GAM + 6, u0, u1, u2)
    n3 = _row4(d, D_PHI + 12, r0, r1, r2, r3) + _row3(d, D_GAM + 9, u0, u1, u2)
    dth = _row4(d, D_POS_R, r0, r1, r2, r3) + _row3(d, D_POS_U, u0, u1, u2)
    dphi = _row4(d, D_POS_R + 4, r0, r1, r2, r3) + _row3(d, D_POS_U + 3, u0, u1, u2)
    return n0, n1, n2, n3, dth, dphi


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _step_one_compliant(st: np.ndarray, prm: np.ndarray, dtr: np.ndarray, u: np.ndarray, key: np.uint64,
                        out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Advance one plant with the compliant drive train one control period (steps 1–5 above)."""
    p = prm[P_LEAD]
    h = prm[P_H]
    inv_h = 1.0 / h
    dt = prm[P_DT]
    nsub = int(prm[P_NSUB])
    dual = prm[P_DUAL] != 0.0
    t0 = st[S_STEP] * dt
    cmd_s = _command(u[U_SCREW], prm, P_MOTOR_S, st[S_THETA_N] + st[S_PHI], st[S_OMEGA_N] + st[S_OMEGA_R], key,
                     st[S_STEP])
    cmd_n = _command(u[U_NUT], prm, P_MOTOR_N, st[S_THETA_N], st[S_OMEGA_N], key, st[S_STEP]) if dual else 0.0
    f_ext = u[U_FORCE]
    mu_nut, mu_hb, c_nut, c_hb = _film_coefficients(prm, st[S_T_NUT], st[S_T_HB])
    fc_bs, fs_bs, s2_bs = _lugre_factors(prm, P_LUGRE_BS, st[S_T_BS], abs(f_ext))
    fc_g, fs_g, s2_g = _lugre_factors(prm, P_LUGRE_G, st[S_T_G], prm[P_NORMAL_LOAD])
    fc_bn, fs_bn, s2_bn = _lugre_factors(prm, P_LUGRE_BN, st[S_T_BN], 0.0)
    dwell = prm[P_DWELL] != 0.0
    if dwell:
        fs_bs = _dwell_static(prm, P_LUGRE_BS, fs_bs, st[S_AGE_BS])
        fs_g = _dwell_static(prm, P_LUGRE_G, fs_g, st[S_AGE_G])
        fs_bn = _dwell_static(prm, P_LUGRE_BN, fs_bn, st[S_AGE_BN])
    sig0_bs, sig1_bs, ivs_bs, d_bs = _lugre_constants(prm, P_LUGRE_BS)
    sig0_g, sig1_g, ivs_g, d_g = _lugre_constants(prm, P_LUGRE_G)
    sig0_bn, sig1_bn, ivs_bn, d_bn = _lugre_constants(prm, P_LUGRE_BN)
    # the motors' own bearings and seals: LuGre on each motor's shaft (when on)
    mbf_s, mbf_n = prm[P_MBF_S] != 0.0, prm[P_MBF_N] != 0.0
    fc_ms = fs_ms = s2_ms = fc_mn = fs_mn = s2_mn = 0.0
    if mbf_s:
        fc_ms, fs_ms, s2_ms = _lugre_factors(prm, P_LUGRE_MS, st[S_T_MS], 0.0)
    if mbf_n:
        fc_mn, fs_mn, s2_mn = _lugre_factors(prm, P_LUGRE_MN, st[S_T_MN], 0.0)
    sig0_ms, sig1_ms, ivs_ms, d_ms = _lugre_constants(prm, P_LUGRE_MS)
    sig0_mn, sig1_mn, ivs_mn, d_mn = _lugre_constants(prm, P_LUGRE_MN)
    z_ms, z_mn, f_ms, f_mn = st[S_Z_MS], st[S_Z_MN], st[S_F_MS], st[S_F_MN]
    x_ms = x_mn = -1.0
    e_ms_ = e_mn_ = 1.0
    e_ms = e_mn = sum_f_ms = sum_f_mn = 0.0
    fms_prev = fmn_prev = 0.0
    lag_e_s, lag_m_s = prm[P_MOTOR_S + M_LAG_E], prm[P_MOTOR_S + M_LAG_M]
    lag_e_n, lag_m_n = prm[P_MOTOR_N + M_LAG_E], prm[P_MOTOR_N + M_LAG_M]
    vib_ma, vib_w = prm[P_MASS] * prm[P_VIB_A], prm[P_VIB_W]
    amp_s, rip_s, kc_s = prm[P_MOTOR_S + M_COG_A], prm[P_MOTOR_S + M_RIP], prm[P_MOTOR_S + M_COG_K]
    amp_n, rip_n, kc_n = prm[P_MOTOR_N + M_COG_A], prm[P_MOTOR_N + M_RIP], prm[P_MOTOR_N + M_COG_K]
    has_cog_s = amp_s != 0.0 or rip_s != 0.0
    has_cog_n = dual and (amp_n != 0.0 or rip_n != 0.0)

    th_n, phi = st[S_THETA_N], st[S_PHI]
    defl, w_n, w_r, defl_rate = st[S_DEFL], st[S_OMEGA_N], st[S_OMEGA_R], st[S_DEFL_RATE]
    z_bs, z_g, z_bn = st[S_Z_BS], st[S_Z_G], st[S_Z_BN]
    tm_s, tm_n = st[S_TM_S], st[S_TM_N]
    f_bs, f_g, f_bn = st[S_F_BS], st[S_F_G], st[S_F_BN]
    cog_s, cog_n = st[S_COG_S], st[S_COG_N]
    sin_s, cos_s, sin_n, cos_n = st[S_SIN_S], st[S_COS_S], st[S_SIN_N], st[S_COS_N]
    kr_s, kr_n = prm[P_MOTOR_S + M_RIP_K], prm[P_MOTOR_N + M_RIP_K]
    rsin_s, rcos_s, rsin_n, rcos_n = st[S_RSIN_S], st[S_RCOS_S], st[S_RSIN_N], st[S_RCOS_N]
    x_bs = x_g = x_bn = -1.0
    fbs_prev = fg_prev = fbn_prev = 0.0
    e_bs_ = e_g_ = e_bn_ = 1.0
    e_bs = e_g = e_bn = e_nut = e_hb = 0.0
    w_motor = w_ext = 0.0
    sum_tau_s = sum_tau_n = sum_f_nut = sum_f_hb = 0.0
    sum_f_bs = sum_f_g = sum_f_bn = 0.0
    # the previous sub-step's oil-film torques, for the first predictor: at the current speeds
    f_nut = c_nut * w_r
    f_hb = c_hb * w_n if dual else 0.0
    for k in range(nsub):
        f_table = _table_force(f_ext, vib_ma, vib_w, t0 + (k + 0.5) * h)
        tmean_s = _lag(cmd_s, tm_s, lag_m_s)
        tmean_n = _lag(cmd_n, tm_n, lag_m_n) if dual else 0.0
        # 1. predictor: the exact linear step with the previous sub-step's forces, for mean velocities
        q_s = (tmean_s + cog_s) - ((f_bs + f_ms) + f_nut)
        q_n = (tmean_n + cog_n) - ((f_bn + f_mn) + f_hb) + f_nut if dual else 0.0
        q_x = f_table - f_g
        if k > 0:  # linear extrapolation of the friction terms from the last two sub-steps
            q_s -= (f_bs - fbs_prev) + (f_ms - fms_prev)
            q_x -= (f_g - fg_prev)
            if dual:
                q_n -= (f_bn - fbn_prev) + (f_mn - fmn_prev)
        fbs_prev, fg_prev, fbn_prev, fms_prev, fmn_prev = f_bs, f_g, f_bn, f_ms, f_mn
        d_p, _, _, _, dth_p, dphi_p = _linear_step(dtr, defl, w_n, w_r, defl_rate, q_s, q_n, q_x)
        wn_bar = dth_p * inv_h
        wr_bar = dphi_p * inv_h
        ws_bar = wn_bar + wr_bar
        v_bar = p * wr_bar - (d_p - defl) * inv_h
        # 2. bristles, exact at the frozen mean velocities
        z_bs, f_bs, x_bs, e_bs_ = lugre_substep(z_bs, w_n + w_r, ws_bar, sig0_bs, sig1_bs, s2_bs, fc_bs, fs_bs,
                                                 ivs_bs, d_bs, h, x_bs, e_bs_)
        z_g, f_g, x_g, e_g_ = lugre_substep(z_g, p * w_r - defl_rate, v_bar, sig0_g, sig1_g, s2_g, fc_g, fs_g,
                                            ivs_g, d_g, h, x_g, e_g_)
        if mbf_s:
            z_ms, f_ms, x_ms, e_ms_ = lugre_substep(z_ms, w_n + w_r, ws_bar, sig0_ms, sig1_ms, s2_ms, fc_ms, fs_ms,
                                                     ivs_ms, d_ms, h, x_ms, e_ms_)
        # 3. motors
        tm_s = _lag(cmd_s, tm_s, lag_e_s)
        if has_cog_s:
            sin_s, cos_s, s_mid = _advance(sin_s, cos_s, h * kc_s * ws_bar)
            if kr_s != 0.0:  # the ripple at its own (electrical) harmonic
                rsin_s, rcos_s, r_mid = _advance(rsin_s, rcos_s, h * kr_s * ws_bar)
                cog_s = _cogging2(tmean_s, rip_s, amp_s, s_mid, r_mid)
            else:
                cog_s = _cogging(tmean_s, rip_s, amp_s, s_mid)
        tau_s = tmean_s + cog_s
        f_nut = c_nut * wr_bar
        if dual:
            z_bn, f_bn, x_bn, e_bn_ = lugre_substep(z_bn, w_n, wn_bar, sig0_bn, sig1_bn, s2_bn, fc_bn, fs_bn,
                                                     ivs_bn, d_bn, h, x_bn, e_bn_)
            if mbf_n:
                z_mn, f_mn, x_mn, e_mn_ = lugre_substep(z_mn, w_n, wn_bar, sig0_mn, sig1_mn, s2_mn, fc_mn, fs_mn,
                                                         ivs_mn, d_mn, h, x_mn, e_mn_)
            tm_n = _lag(cmd_n, tm_n, lag_e_n)
            if has_cog_n:
                sin_n, cos_n, s_mid = _advance(sin_n, cos_n, h * kc_n * wn_bar)
                if kr_n != 0.0:
                    rsin_n, rcos_n, r_mid = _advance(rsin_n, rcos_n, h * kr_n * wn_bar)
                    cog_n = _cogging2(tmean_n, rip_n, amp_n, s_mid, r_mid)
                else:
                    cog_n = _cogging(tmean_n, rip_n, amp_n, s_mid)
            tau_n = tmean_n + cog_n
            f_hb = c_hb * wn_bar
            q_n = (tau_n - ((f_bn + f_mn) + f_hb)) + f_nut
        else:
            tau_n = 0.0
            q_n = 0.0
        # 4. mechanics: the exact linear step with the held forces
        q_s = tau_s - ((f_bs + f_ms) + f_nut)
        q_x = f_table - f_g
        d1, w_n, w_r, defl_rate, dth, dphi = _linear_step(dtr, defl, w_n, w_r, defl_rate, q_s, q_n, q_x)
        dths = dth + dphi
        dx = p * dphi - (d1 - defl)
        th_n += dth
        phi += dphi
        defl = d1
        # energy ledger: each held force times its exact displacement
        e_bs += f_bs * dths
        e_g += f_g * dx
        e_bn += f_bn * dth
        if mbf_s:
            e_ms += f_ms * dths
            sum_f_ms += f_ms
        if mbf_n:
            e_mn += f_mn * dth
            sum_f_mn += f_mn
        e_nut += f_nut * dphi
        e_hb += f_hb * dth
        w_motor += tau_s * dths + tau_n * dth
        w_ext += f_table * dx
        sum_tau_s += tau_s
        sum_tau_n += tau_n
        sum_f_nut += f_nut
        sum_f_hb += f_hb
        sum_f_bs += f_bs
        sum_f_g += f_g
        sum_f_bn += f_bn

    t_amb = _thermal_step(st, prm, t0, e_bs, e_g, e_bn, e_nut, e_hb)
    _motor_bearings_end(st, prm, out, mbf_s, mbf_n, z_ms, z_mn, f_ms, f_mn, e_ms, e_mn, sum_f_ms, sum_f_mn, t_amb)
    if dwell:  # contact ages, from each component's displacement over the period
        d_th, d_phi = th_n - st[S_THETA_N], phi - st[S_PHI]
        d_x = p * d_phi - (defl - st[S_DEFL])
        st[S_AGE_BS] = _contact_age(prm, P_LUGRE_BS, st[S_AGE_BS], d_th + d_phi, dt)
        st[S_AGE_G] = _contact_age(prm, P_LUGRE_G, st[S_AGE_G], d_x, dt)
        st[S_AGE_BN] = _contact_age(prm, P_LUGRE_BN, st[S_AGE_BN], d_th, dt)
    st[S_THETA_N], st[S_PHI], st[S_OMEGA_N], st[S_OMEGA_R] = th_n, phi, w_n, w_r
    st[S_DEFL], st[S_DEFL_RATE] = defl, defl_rate
    st[S_Z_BS], st[S_Z_G], st[S_Z_BN] = z_bs, z_g, z_bn
    st[S_TM_S], st[S_TM_N] = tm_s, tm_n
    st[S_F_BS], st[S_F_G], st[S_F_BN] = f_bs, f_g, f_bn
    st[S_COG_S], st[S_COG_N] = cog_s, cog_n
    st[S_SIN_S], st[S_COS_S] = _renormalise(sin_s, cos_s)
    st[S_SIN_N], st[S_COS_N] = _renormalise(sin_n, cos_n)
    if kr_s != 0.0:
        st[S_RSIN_S], st[S_RCOS_S] = _renormalise(rsin_s, rcos_s)
    if kr_n != 0.0:
        st[S_RSIN_N], st[S_RCOS_N] = _renormalise(rsin_n, rcos_n)
    st[S_STEP] = st[S_STEP] + 1.0
    x_table = table_with_growth(prm, p * phi - defl, st[S_T_NUT])
    _write_outputs(st, prm, key, out, th_n, phi, x_table, tm_s, tm_n, sum_tau_s, sum_tau_n, sum_f_bs,
                   sum_f_g, sum_f_bn, sum_f_nut, sum_f_hb, e_bs, e_g, e_bn, e_nut, e_hb, mu_nut, mu_hb, w_motor,
                   w_ext, t_amb)


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def step_batch_compliant(state: np.ndarray, params: np.ndarray, drivetrain: np.ndarray, inputs: np.ndarray,
                         keys: np.ndarray, out: np.ndarray) -> int:  # pragma: no cover - compiled
    """Advance every compliant plant one control period; return 0, or 1 + index of a plant with bad input."""
    code = first_bad_input(inputs)
    if code != 0:
        return code
    step_range_compliant(state, params, drivetrain, inputs, keys, out, np.int64(0), state.shape[0])  # not a literal
    return 0


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _lane_block(state: np.ndarray, params: np.ndarray, drivetrain: np.ndarray, inputs: np.ndarray, keys: np.ndarray,
                out: np.ndarray, index: Buffer, count: int, nsub: int) -> None:
    # pragma: no cover - compiled
    """One block on the lanes; the plants it hands back (phase advance too large) take the scalar step."""
    # int64, never a literal: one compiled run_block for every call site
    if run_block(state, params, drivetrain, inputs, keys, out, index, np.int64(count), np.int64(nsub)) > 0:
        for ln in range(count):
            if index[ln] >= 0.0:
                j = int(index[ln])
                step_one_compliant(state[j], params[j], drivetrain[j], inputs[j], keys[j], out[j])


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def step_range_compliant(state: np.ndarray, params: np.ndarray, drivetrain: np.ndarray, inputs: np.ndarray,
                         keys: np.ndarray, out: np.ndarray, lo: int, hi: int) -> None:  # pragma: no cover - compiled
    """Advance the plants ``lo … hi − 1`` one control period (inputs already checked).

    Plants of the lanes' configuration (:func:`ddhls_gym.physics.lanes.lane_eligible`) go in blocks of
    ``LANES`` with the same sub-step count, in index order; the others take the scalar step. A plant's
    numbers depend only on that plant, so any split of a batch into ranges (threads) gives the same bits.
    """
    index = stack_buffer(8)  # the block's plant indices (as float64); LANES = 8, checked at import
    count = 0
    nsub = -1
    for i in range(lo, hi):
        prm = params[i]
        if not lane_eligible(prm):
            step_one_compliant(state[i], prm, drivetrain[i], inputs[i], keys[i], out[i])
            continue
        ns = int(prm[P_NSUB])
        if count > 0 and ns != nsub:
            _lane_block(state, params, drivetrain, inputs, keys, out, index, count, nsub)
            count = 0
        index[count] = i
        nsub = ns
        count += 1
        if count == LANES:
            _lane_block(state, params, drivetrain, inputs, keys, out, index, count, nsub)
            count = 0
    if count > 0:
        _lane_block(state, params, drivetrain, inputs, keys, out, index, count, nsub)


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def step_one_compliant(st: np.ndarray, prm: np.ndarray, dtr: np.ndarray, u: np.ndarray, key: np.uint64,
                       out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Advance one compliant plant one control period by the scalar step (any configuration)."""
    _step_one_compliant(st, prm, dtr, u, key, out)

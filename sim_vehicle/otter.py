"""The Maritime Robotics Otter USV: a 3-DOF surge-sway-yaw model with two propellers.

Frames: NED local plane, x north (m), y east (m), yaw psi clockwise from north
(rad); body frame u forward, v to starboard (m/s), r clockwise (rad/s).
Model (Fossen 2021, Handbook of Marine Craft Hydrodynamics and Motion Control,
2nd ed., ch. 6 and 8), in the velocity relative to the water nu_r = nu - nu_c:

    M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r = tau,     eta' = R(psi) (nu_r + nu_c)

with M = M_RB + M_A about the coordinate origin midships, C = C_RB + C_A
(the Munk yaw moment of C_A neglected, as Fossen does for the Otter), D the
linear surge and yaw damping, quadratic yaw damping and the cross-flow drag
of strip theory (sway and yaw), and tau from two fixed propellers at +-0.395 m
(differential thrust: yaw moment = arm x (left - right)).  A current nu_c
enters only through nu_r: zero thrust in a current drifts the hull with it.

Figures read from Fossen's published Otter model (MSS VESSELS/otter.m and
PythonVehicleSimulator vehicles/otter.py, T. I. Fossen; no code taken):
hull 55 kg + payload 25 kg, L = 2.0 m, B = 1.08 m, pontoon beam 0.25 m at
y = +-0.395 m, block coefficient 0.4, CG of hull (0.2, 0, -0.2) m and payload
(0, 0, -0.35) m, yaw radius of gyration 0.25 L, added mass Xu' = -0.1 m,
Yv' = -1.5 m, Nr' = -1.7 Iz, Xu = -24.4 g / Umax with Umax = 6 kn, yaw time
constant 1 s (Nr = -M66 / 1 s), sway time constant 1 s (Yv = -M22 / 1 s, MSS 2024) and quadratic yaw
damping 10 |Nr|, Hoerner's 2-D
cross-flow coefficient (about 1.0 at B_pont / 2T = 0.64), propeller thrust
k_pos = 0.02216 / 2 and k_neg = 0.01289 / 2 N/(rad/s)^2 each, limited by the
bollard pulls 24.4 kgf ahead and 13.6 kgf astern for the pair, propeller lag
1 s (shaft speed; here applied to the thrust).

Pure functions of (state, inputs, dt), plain floats and ``math`` (the
lockstep calls them ~10^4 times per simulated minute and vessel).
"""
from __future__ import annotations

import math
from typing import NamedTuple

# ---------------------------------------------------------------- main data
G_M_S2 = 9.81
RHO_WATER_KG_M3 = 1025.0
LENGTH_M = 2.0
BEAM_M = 1.08
HULL_MASS_KG = 55.0
PAYLOAD_KG = 25.0
MASS_KG = HULL_MASS_KG + PAYLOAD_KG
_HULL_CG_X_M = 0.2                      # CG of the hull alone, ahead of midships
_PAYLOAD_X_M = 0.0
CG_X_M = (HULL_MASS_KG * _HULL_CG_X_M + PAYLOAD_KG * _PAYLOAD_X_M) / MASS_KG   # 0.1375 m
_R66_M = 0.25 * LENGTH_M                # yaw radius of gyration of the hull
# Yaw inertia about the CG: hull's gyration plus its CG offset from the common CG (payload on the centre line).
IZ_CG_KG_M2 = HULL_MASS_KG * _R66_M ** 2 + HULL_MASS_KG * CG_X_M ** 2
PONTOON_BEAM_M = 0.25
PONTOON_Y_M = 0.395                     # lateral arm of each propeller (centre line of a pontoon)
_BLOCK_COEFF = 0.4
DRAFT_M = MASS_KG / RHO_WATER_KG_M3 / (2.0 * _BLOCK_COEFF * PONTOON_BEAM_M * LENGTH_M)   # ~0.195 m

# ------------------------------------------------------- mass (rigid + added)
X_UDOT_KG = -0.1 * HULL_MASS_KG
Y_VDOT_KG = -1.5 * HULL_MASS_KG
N_RDOT_KG_M2 = -1.7 * IZ_CG_KG_M2
M11 = MASS_KG - X_UDOT_KG                               # 85.5 kg
M22 = MASS_KG - Y_VDOT_KG                               # 162.5 kg
M26 = MASS_KG * CG_X_M                                  # 11.0 kg m (sway-yaw coupling of M_RB at midships)
M66 = IZ_CG_KG_M2 + MASS_KG * CG_X_M ** 2 - N_RDOT_KG_M2   # ~41.4 kg m^2
_DET_VR = M22 * M66 - M26 * M26

# ------------------------------------------------------------------ damping
U_MAX_M_S = 6.0 * 0.5144                # 6 kn, the speed at which bollard pull balances surge damping
BOLLARD_AHEAD_N = 24.4 * G_M_S2         # both propellers
BOLLARD_ASTERN_N = 13.6 * G_M_S2
X_U_N_S_M = -BOLLARD_AHEAD_N / U_MAX_M_S                # ~ -77.6 N s/m
_T_SWAY_S = 1.0
Y_V_N_S_M = -M22 / _T_SWAY_S                            # linear sway damping (MSS otter.m, 2024)
_T_YAW_S = 1.0
N_R_N_M_S = -M66 / _T_YAW_S                             # ~ -41.4 N m s
N_RR_N_M_S2 = 10.0 * -N_R_N_M_S                         # quadratic yaw damping
HOERNER_CD = 1.0                        # Hoerner's 2-D cross-flow drag at B_pont / 2T = 0.64
_CF_K = 0.5 * RHO_WATER_KG_M3 * DRAFT_M * HOERNER_CD    # N s^2/m^3 per metre of hull length
_CF_STRIPS = 10
_CF_DX_M = LENGTH_M / _CF_STRIPS
_CF_X_M = tuple(-0.5 * LENGTH_M + (k + 0.5) * _CF_DX_M for k in range(_CF_STRIPS))

# -------------------------------------------------------------- propellers
THRUST_AHEAD_MAX_N = 0.5 * BOLLARD_AHEAD_N              # ~119.7 N per propeller
THRUST_ASTERN_MAX_N = 0.5 * BOLLARD_ASTERN_N            # ~66.7 N per propeller
PROP_TIME_CONSTANT_S = 1.0
# Largest yaw moment: one propeller full ahead, the other full astern.
YAW_MOMENT_MAX_N_M = PONTOON_Y_M * (THRUST_AHEAD_MAX_N + THRUST_ASTERN_MAX_N)


class OtterState(NamedTuple):
    """Pose (m, m, rad), velocity relative to the water in the body frame (m/s, m/s, rad/s)
    and the thrust of each propeller (N, + ahead).

    A NamedTuple rather than a frozen dataclass: as immutable and typed, and built several
    times per tick and vessel in the lockstep, where a dataclass's __init__ costs 5x more.
    """

    x_m: float
    y_m: float
    yaw_rad: float
    u_r_m_s: float = 0.0
    v_r_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    thrust_left_n: float = 0.0
    thrust_right_n: float = 0.0

    @property
    def speed_m_s(self) -> float:
        """Surge speed through the water (what the unicycle's speed_m_s is)."""
        return self.u_r_m_s


def thrust_of(motor: float) -> float:
    """Steady thrust (N) of one propeller for a motor command in [-1, 1] (linearised, as MOT_THST_EXPO)."""
    motor = -1.0 if motor < -1.0 else 1.0 if motor > 1.0 else motor
    return motor * (THRUST_AHEAD_MAX_N if motor >= 0.0 else THRUST_ASTERN_MAX_N)


def cross_flow(v_r: float, r: float) -> tuple[float, float]:
    """Cross-flow drag (strip theory): sway force (N) and yaw moment (N m) of the relative sway and yaw."""
    y_n = n_nm = 0.0
    for x in _CF_X_M:
        w = v_r + x * r
        f = -_CF_K * abs(w) * w * _CF_DX_M
        y_n += f
        n_nm += x * f
    return y_n, n_nm


def wind_force(yaw_rad: float, drift_north_m_s: float, drift_east_m_s: float) -> tuple[float, float]:
    """Body-frame wind force (N surge, N sway) that, on a hull at rest, balances the water's drag at the
    leeway drift given (m/s, NED): so a still hull drifts at the drift velocity, as the unicycle does."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    du = c * drift_north_m_s + s * drift_east_m_s
    dv = -s * drift_north_m_s + c * drift_east_m_s
    return -X_U_N_S_M * du, -Y_V_N_S_M * dv + _CF_K * LENGTH_M * abs(dv) * dv


def step(state: OtterState, motor_left: float, motor_right: float, current_north_m_s: float,
         current_east_m_s: float, wind_n: tuple[float, float], dt_s: float) -> OtterState:
    """One semi-implicit Euler step of dt_s (keep it <= 0.02 s) under motor commands in [-1, 1].

    ``wind_n`` is the body-frame wind force (N surge, N sway) of :func:`wind_force`.
    """
    # Propellers: first-order lag toward the commanded thrust.
    a = 1.0 - math.exp(-dt_s / PROP_TIME_CONSTANT_S)
    t_l = state.thrust_left_n + (thrust_of(motor_left) - state.thrust_left_n) * a
    t_r = state.thrust_right_n + (thrust_of(motor_right) - state.thrust_right_n) * a
    u, v, r = state.u_r_m_s, state.v_r_m_s, state.yaw_rate_rad_s
    y_cf, n_cf = cross_flow(v, r)
    # -C_RB(nu_r) nu_r - C_A(nu_r) nu_r (Munk moment neglected) - D(nu_r) nu_r + tau
    f_x = (t_l + t_r + wind_n[0] + MASS_KG * (v + CG_X_M * r) * r - Y_VDOT_KG * v * r + X_U_N_S_M * u)
    f_y = (wind_n[1] - MASS_KG * u * r + X_UDOT_KG * u * r + Y_V_N_S_M * v + y_cf)
    f_n = (PONTOON_Y_M * (t_l - t_r) - MASS_KG * CG_X_M * u * r + N_R_N_M_S * r
           - N_RR_N_M_S2 * abs(r) * r + n_cf)
    u += dt_s * f_x / M11
    v += dt_s * (M66 * f_y - M26 * f_n) / _DET_VR
    r += dt_s * (M22 * f_n - M26 * f_y) / _DET_VR
    # Pose from the ground velocity: relative velocity plus the current (NED).
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    vn = c * u - s * v + current_north_m_s
    ve = s * u + c * v + current_east_m_s
    yaw = math.fmod(state.yaw_rad + r * dt_s + math.pi, 2.0 * math.pi)
    yaw = (yaw + 2.0 * math.pi if yaw <= 0.0 else yaw) - math.pi
    return OtterState(state.x_m + vn * dt_s, state.y_m + ve * dt_s, yaw, u, v, r, t_l, t_r)


def ground_velocity(state: OtterState, current_north_m_s: float, current_east_m_s: float) -> tuple[float, float]:
    """Velocity over ground (m/s north, m/s east): R(psi) nu_r + v_c."""
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    return (c * state.u_r_m_s - s * state.v_r_m_s + current_north_m_s,
            s * state.u_r_m_s + c * state.v_r_m_s + current_east_m_s)

"""FCS1 of Table 2: the Pixhawk default, PX4's multicopter cascade with PX4's default gains.

position P -> velocity PID -> acceleration to thrust vector with tilt limit -> attitude P
(quaternion error) -> body-rate PID, as PX4's PositionControl, AttitudeControl and RateControl.

Mapping to this vehicle (PX4 works in normalised thrust and torque):
- normalised thrust 1 is the four rotors' full thrust 4 f_max, so the hover thrust
  MPC_THR_HOVER = m g / (4 f_max) comes from the airframe (0.30 for the paper's quadrotor);
- normalised torque 1 is the torque of a +/-0.5 actuator swing on every rotor, PX4's normalised
  quad-X allocation: 2 l f_max about roll and pitch, 2 c_d omega_max^2 about yaw.
At 25 Hz the rate loop's D term acts on a one-step gyro difference and leaves a lightly damped
mode at the Nyquist frequency (ERRATA, "The Pixhawk default cascade at 25 Hz"): the `25hz` set,
the default, has MC_ROLLRATE_D = MC_PITCHRATE_D = 0; `px4` keeps every PX4 default.
"""

from __future__ import annotations

import math

from ..scalar import clamp
from ..signals import Setpoint, StateEstimate, Wrench
from .base import FlightControlSystem, span

PX4_DEFAULTS = {
    "MPC_XY_P": 0.95,  # 1/s
    "MPC_XY_VEL_P_ACC": 1.8,  # (m/s^2)/(m/s)
    "MPC_XY_VEL_I_ACC": 0.4,  # (m/s^2)/m
    "MPC_XY_VEL_D_ACC": 0.2,  # (m/s^2)/(m/s^2)
    "MPC_Z_P": 1.0,  # 1/s
    "MPC_Z_VEL_P_ACC": 4.0,
    "MPC_Z_VEL_I_ACC": 2.0,
    "MPC_Z_VEL_D_ACC": 0.0,
    "MPC_XY_VEL_MAX": 12.0,  # m/s
    "MPC_Z_VEL_MAX_UP": 3.0,  # m/s
    "MPC_Z_VEL_MAX_DN": 1.5,  # m/s
    "MPC_TILTMAX_AIR": 45.0,  # deg
    "MPC_THR_MIN": 0.12,  # normalised collective thrust
    "MPC_THR_MAX": 1.0,
    "MC_ROLL_P": 6.5,  # 1/s
    "MC_PITCH_P": 6.5,
    "MC_YAW_P": 2.8,
    "MC_ROLLRATE_MAX": 220.0,  # deg/s
    "MC_PITCHRATE_MAX": 220.0,
    "MC_YAWRATE_MAX": 200.0,
    "MC_ROLLRATE_P": 0.15,  # normalised torque per rad/s
    "MC_ROLLRATE_I": 0.2,
    "MC_ROLLRATE_D": 0.003,
    "MC_PITCHRATE_P": 0.15,
    "MC_PITCHRATE_I": 0.2,
    "MC_PITCHRATE_D": 0.003,
    "MC_YAWRATE_P": 0.2,
    "MC_YAWRATE_I": 0.1,
    "MC_YAWRATE_D": 0.0,
    "MC_RR_INT_LIM": 0.3,  # normalised torque
    "MC_PR_INT_LIM": 0.3,
    "MC_YR_INT_LIM": 0.3,
}


# PX4's own @min/@max of each parameter (src/modules/mc_pos_control/
# multicopter_position_control_{gain,limits}_params.c, mc_att_control/mc_att_control_params.c,
# mc_rate_control/mc_rate_control_params.c). Where PX4 states no maximum (the I gains, the
# integrator limits, MC_PITCHRATE_D and MC_YAWRATE_D), the bench's: 10 and 1 normalised torque,
# and MC_ROLLRATE_D's 0.01.
PX4_RANGES = {
    "MPC_XY_P": span(0.0, 2.0), "MPC_XY_VEL_P_ACC": span(1.2, 5.0),
    "MPC_XY_VEL_I_ACC": span(0.0, 60.0), "MPC_XY_VEL_D_ACC": span(0.1, 2.0),
    "MPC_Z_P": span(0.1, 1.5), "MPC_Z_VEL_P_ACC": span(2.0, 15.0),
    "MPC_Z_VEL_I_ACC": span(0.2, 3.0), "MPC_Z_VEL_D_ACC": span(0.0, 2.0),
    "MPC_XY_VEL_MAX": span(0.0, 20.0), "MPC_Z_VEL_MAX_UP": span(0.5, 8.0),
    "MPC_Z_VEL_MAX_DN": span(0.5, 4.0), "MPC_TILTMAX_AIR": span(20.0, 89.0),
    "MPC_THR_MIN": span(0.05, 0.5), "MPC_THR_MAX": span(0.0, 1.0),
    "MC_ROLL_P": span(0.0, 12.0), "MC_PITCH_P": span(0.0, 12.0), "MC_YAW_P": span(0.0, 5.0),
    "MC_ROLLRATE_MAX": span(0.0, 1800.0), "MC_PITCHRATE_MAX": span(0.0, 1800.0),
    "MC_YAWRATE_MAX": span(0.0, 1800.0),
    "MC_ROLLRATE_P": span(0.01, 0.5), "MC_ROLLRATE_I": span(0.0, 10.0),
    "MC_ROLLRATE_D": span(0.0, 0.01),
    "MC_PITCHRATE_P": span(0.01, 0.6), "MC_PITCHRATE_I": span(0.0, 10.0),
    "MC_PITCHRATE_D": span(0.0, 0.01),
    "MC_YAWRATE_P": span(0.0, 0.6), "MC_YAWRATE_I": span(0.0, 10.0),
    "MC_YAWRATE_D": span(0.0, 0.01),
    "MC_RR_INT_LIM": span(0.0, 1.0), "MC_PR_INT_LIM": span(0.0, 1.0),
    "MC_YR_INT_LIM": span(0.0, 1.0),
}


class PX4Cascade(FlightControlSystem):
    name = "fcs1"
    parameter_sets = {
        "px4": dict(PX4_DEFAULTS),
        "25hz": dict(PX4_DEFAULTS, MC_ROLLRATE_D=0.0, MC_PITCHRATE_D=0.0),
    }
    default_set = "25hz"
    ranges = PX4_RANGES
    internals = ("vel_sp_x", "vel_sp_y", "vel_sp_z", "acc_sp_x", "acc_sp_y", "acc_sp_z",
                 "thrust_norm", "att_sp_roll", "att_sp_pitch", "rate_sp_p", "rate_sp_q",
                 "rate_sp_r", "rate_int_p", "rate_int_q", "rate_int_r")

    def __init__(self, airframe, dt, param_set=None, overrides=None) -> None:
        super().__init__(airframe, dt, param_set, overrides)
        a, k = airframe, self.params
        f_max = a.rotor_thrust_max
        self.thrust_full = 4.0 * f_max  # N at normalised thrust 1
        self.hover_thrust = a.hover_thrust / self.thrust_full  # MPC_THR_HOVER
        self.torque_full = (2.0 * a.arm * f_max, 2.0 * a.arm * f_max,
                            2.0 * a.cd * a.omega_max * a.omega_max)
        self.tilt_max = math.radians(k["MPC_TILTMAX_AIR"])
        self.rate_max = tuple(math.radians(k[n]) for n in
                              ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX"))
        self.rate_p = (k["MC_ROLLRATE_P"], k["MC_PITCHRATE_P"], k["MC_YAWRATE_P"])
        self.rate_i = (k["MC_ROLLRATE_I"], k["MC_PITCHRATE_I"], k["MC_YAWRATE_I"])
        self.rate_d = (k["MC_ROLLRATE_D"], k["MC_PITCHRATE_D"], k["MC_YAWRATE_D"])
        self.rate_int_lim = (k["MC_RR_INT_LIM"], k["MC_PR_INT_LIM"], k["MC_YR_INT_LIM"])
        self.att_p = (k["MC_ROLL_P"], k["MC_PITCH_P"], k["MC_YAW_P"])
        self.vel_int = [0.0, 0.0, 0.0]
        self.vel_prev = [0.0, 0.0, 0.0]
        self.rate_int = [0.0, 0.0, 0.0]
        self.rate_prev = [0.0, 0.0, 0.0]
        self.vel_sp = [0.0, 0.0, 0.0]
        self.acc_sp = [0.0, 0.0, 0.0]
        self.rate_sp = [0.0, 0.0, 0.0]
        self.thrust_norm = 0.0
        self.att_sp = [0.0, 0.0]
        self.first = True

    def reset(self) -> None:
        for buf in (self.vel_int, self.vel_prev, self.rate_int, self.rate_prev, self.vel_sp,
                    self.acc_sp, self.rate_sp):
            buf[0] = buf[1] = buf[2] = 0.0
        self.thrust_norm = 0.0
        self.att_sp[0] = self.att_sp[1] = 0.0
        self.first = True

    def update(self, est: StateEstimate, sp: Setpoint, out: Wrench) -> Wrench:
        k, dt = self.params, self.dt
        pos = (est.x, est.y, est.z)
        vel = (est.vx, est.vy, est.vz)
        if self.first:
            self.vel_prev[0], self.vel_prev[1], self.vel_prev[2] = vel
            self.rate_prev[0], self.rate_prev[1], self.rate_prev[2] = est.p, est.q, est.r
            self.first = False
        # PositionControl::_positionControl: P on position plus velocity feed-forward, limited.
        vsp = self.vel_sp
        vsp[0] = (sp.x - pos[0]) * k["MPC_XY_P"] + sp.vx
        vsp[1] = (sp.y - pos[1]) * k["MPC_XY_P"] + sp.vy
        vsp[2] = clamp((sp.z - pos[2]) * k["MPC_Z_P"] + sp.vz,
                       -k["MPC_Z_VEL_MAX_UP"], k["MPC_Z_VEL_MAX_DN"])
        vxy = math.hypot(vsp[0], vsp[1])
        if vxy > k["MPC_XY_VEL_MAX"]:
            s = k["MPC_XY_VEL_MAX"] / vxy
            vsp[0] *= s
            vsp[1] *= s
        # PositionControl::_velocityControl: PID on velocity, D on the measured velocity's change.
        gains_p = (k["MPC_XY_VEL_P_ACC"], k["MPC_XY_VEL_P_ACC"], k["MPC_Z_VEL_P_ACC"])
        gains_i = (k["MPC_XY_VEL_I_ACC"], k["MPC_XY_VEL_I_ACC"], k["MPC_Z_VEL_I_ACC"])
        gains_d = (k["MPC_XY_VEL_D_ACC"], k["MPC_XY_VEL_D_ACC"], k["MPC_Z_VEL_D_ACC"])
        acc = self.acc_sp
        ff = (sp.ax, sp.ay, sp.az)
        g = self.airframe.g
        for i in range(3):
            err = vsp[i] - vel[i]
            vdot = (vel[i] - self.vel_prev[i]) / dt
            acc[i] = ff[i] + gains_p[i] * err + self.vel_int[i] - gains_d[i] * vdot
            self.vel_int[i] = clamp(self.vel_int[i] + gains_i[i] * err * dt, -g, g)
            self.vel_prev[i] = vel[i]
        # PositionControl::_accelerationControl (MPC_ACC_DECOUPLE): body z axis along the
        # horizontal acceleration and gravity, tilt-limited; collective thrust so that the hover
        # thrust balances g, projected on the body axis.
        bx, by, bz = -acc[0], -acc[1], g
        n = math.sqrt(bx * bx + by * by + bz * bz)
        bx, by, bz = bx / n, by / n, bz / n
        if math.acos(clamp(bz, -1.0, 1.0)) > self.tilt_max:  # ControlMath::limitTilt
            h = math.hypot(bx, by)
            sin_t = math.sin(self.tilt_max)
            bx, by, bz = bx / h * sin_t, by / h * sin_t, math.cos(self.tilt_max)
        thrust_ned_z = acc[2] * (self.hover_thrust / g) - self.hover_thrust
        collective = min(thrust_ned_z / bz, -k["MPC_THR_MIN"])
        self.thrust_norm = clamp(-collective, k["MPC_THR_MIN"], k["MPC_THR_MAX"])
        # ControlMath::bodyzToAttitude: body x = y_C x body z with y_C the heading rotated by
        # pi/2, body y = body z x body x; roll and pitch of that rotation (ZYX).
        yaw = sp.yaw
        cy, sy = math.cos(yaw), math.sin(yaw)
        xx, xy, xz = cy * bz, sy * bz, -sy * by - cy * bx
        nx = math.sqrt(xx * xx + xy * xy + xz * xz)
        xx, xy, xz = xx / nx, xy / nx, xz / nx
        yz = bx * xy - by * xx
        pitch_sp = math.asin(clamp(-xz, -1.0, 1.0))
        roll_sp = math.atan2(yz, bz)
        self.att_sp[0], self.att_sp[1] = roll_sp, pitch_sp
        # AttitudeControl: rate setpoint from the quaternion error q^-1 * q_sp.
        qe_w, qe_x, qe_y, qe_z = _quat_error(est.phi, est.theta, est.psi, roll_sp, pitch_sp, yaw)
        sgn = 1.0 if qe_w >= 0.0 else -1.0
        rsp = self.rate_sp
        err_att = (2.0 * sgn * qe_x, 2.0 * sgn * qe_y, 2.0 * sgn * qe_z)
        for i in range(3):
            rsp[i] = clamp(self.att_p[i] * err_att[i], -self.rate_max[i], self.rate_max[i])
        rsp[2] += clamp(sp.yaw_rate, -self.rate_max[2], self.rate_max[2])
        # RateControl: PID on body rates, D on the measured rate's change, I with PX4's
        # error-dependent factor and limit.
        rates = (est.p, est.q, est.r)
        torque = [0.0, 0.0, 0.0]
        for i in range(3):
            err = rsp[i] - rates[i]
            rdot = (rates[i] - self.rate_prev[i]) / dt
            torque[i] = clamp(self.rate_p[i] * err + self.rate_int[i] - self.rate_d[i] * rdot,
                              -1.0, 1.0)
            i_factor = err / math.radians(400.0)
            i_factor = max(0.0, 1.0 - i_factor * i_factor)
            lim = self.rate_int_lim[i]
            self.rate_int[i] = clamp(self.rate_int[i] + i_factor * self.rate_i[i] * err * dt,
                                     -lim, lim)
            self.rate_prev[i] = rates[i]
        out.u_z = self.thrust_norm * self.thrust_full
        out.u_phi = torque[0] * self.torque_full[0]
        out.u_theta = torque[1] * self.torque_full[1]
        out.u_psi = torque[2] * self.torque_full[2]
        return out

    def internal_values(self, out: list) -> None:
        v = (self.vel_sp[0], self.vel_sp[1], self.vel_sp[2], self.acc_sp[0], self.acc_sp[1],
             self.acc_sp[2], self.thrust_norm, self.att_sp[0], self.att_sp[1], self.rate_sp[0],
             self.rate_sp[1], self.rate_sp[2], self.rate_int[0], self.rate_int[1],
             self.rate_int[2])
        for i, x in enumerate(v):
            out[i] = x


def _quat(phi: float, theta: float, psi: float):
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _quat_error(phi, theta, psi, phi_sp, theta_sp, psi_sp):
    """q^-1 * q_sp: the rotation from the current to the desired attitude, in body axes."""
    w1, x1, y1, z1 = _quat(phi, theta, psi)
    w2, x2, y2, z2 = _quat(phi_sp, theta_sp, psi_sp)
    x1, y1, z1 = -x1, -y1, -z1
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)

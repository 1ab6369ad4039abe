"""Control allocation: wrench (u_z, u_phi, u_theta, u_psi) to four motor commands in 0..1.

The rotor speeds squared solve eq. (14); the inverse is closed-form for the quad-X matrix. Motor
order and spin are PX4 quad-X (0 front-right CCW, 1 back-left CCW, 2 front-left CW, 3 back-right
CW). Roll and pitch rows are those of eqs. (13)-(14); the yaw row has the opposite sign to the
print, because a CCW rotor's reaction torque yaws an FRD body positively (docs/plant.md, item 3):
this is the spin PX4's own mixer assumes, so a real Pixhawk flies the same plant. The rotor model
of the plant maps a command c to a speed Omega = c * omega_max, so c = sqrt(Omega^2) / omega_max.

Saturation follows PX4's priorities: thrust, roll and pitch are allocated first, then as much of
the yaw torque as still fits; whatever remains outside [0, omega_max^2] is clipped.
"""

from __future__ import annotations

import math

from .airframe import Airframe

# Sign of each rotor's reaction torque about body z (FRD): CCW rotors 0, 1 positive.
YAW_SIGN = (1.0, 1.0, -1.0, -1.0)
# Sign of each rotor's thrust in the roll and pitch torques, eq. (13).
ROLL_SIGN = (-1.0, 1.0, 1.0, -1.0)
PITCH_SIGN = (1.0, -1.0, 1.0, -1.0)


class Mixer:
    def __init__(self, airframe: Airframe) -> None:
        self.ct = airframe.ct
        self.l_ct = airframe.arm * airframe.ct
        self.cd = airframe.cd
        self.w2_max = airframe.omega_max * airframe.omega_max
        self.inv_omega_max = 1.0 / airframe.omega_max
        self.w2 = [0.0, 0.0, 0.0, 0.0]
        self.base = [0.0, 0.0, 0.0, 0.0]  # Omega_i^2 of thrust, roll and pitch alone
        self.saturated = False
        # The wrench the rotors actually produce after saturation (eq. 14 forward), which the
        # flight control system may use in place of the one it asked for (like PX4's control
        # allocator status).
        self.achieved = [0.0, 0.0, 0.0, 0.0]

    def mix(self, u_z: float, u_phi: float, u_theta: float, u_psi: float, out: list) -> list:
        """Fill ``out`` (length 4) with motor commands 0..1 and return it."""
        # Inverse of eq. (14), without yaw: Omega_i^2 = u_z/(4ct) + s_phi u_phi/(4 l ct) + ...
        a = u_z / (4.0 * self.ct)
        r = u_phi / (4.0 * self.l_ct)
        p = u_theta / (4.0 * self.l_ct)
        y = u_psi / (4.0 * self.cd)
        hi = self.w2_max
        base = self.base
        # Largest yaw share k in [0, 1] that keeps every rotor inside [0, hi] (if any does).
        k = 1.0
        for i in range(4):
            b = base[i] = a + ROLL_SIGN[i] * r + PITCH_SIGN[i] * p
            d = YAW_SIGN[i] * y
            if d > 0.0 and b + d > hi:
                share = (hi - b) / d
            elif d < 0.0 and b + d < 0.0:
                share = -b / d
            else:
                continue
            share = share if share > 0.0 else 0.0  # max(0, share), NaN to 0
            if share < k:
                k = share
        self.saturated = k < 1.0
        w2 = self.w2
        for i in range(4):
            v = base[i] + k * YAW_SIGN[i] * y
            if v < 0.0:
                v = 0.0
                self.saturated = True
            elif v > hi:
                v = hi
                self.saturated = True
            w2[i] = v
            out[i] = math.sqrt(v) * self.inv_omega_max
        ach = self.achieved
        ach[0] = self.ct * (w2[0] + w2[1] + w2[2] + w2[3])
        ach[1] = self.l_ct * (ROLL_SIGN[0] * w2[0] + ROLL_SIGN[1] * w2[1] + ROLL_SIGN[2] * w2[2]
                              + ROLL_SIGN[3] * w2[3])
        ach[2] = self.l_ct * (PITCH_SIGN[0] * w2[0] + PITCH_SIGN[1] * w2[1]
                              + PITCH_SIGN[2] * w2[2] + PITCH_SIGN[3] * w2[3])
        ach[3] = self.cd * (YAW_SIGN[0] * w2[0] + YAW_SIGN[1] * w2[1] + YAW_SIGN[2] * w2[2]
                            + YAW_SIGN[3] * w2[3])
        return out

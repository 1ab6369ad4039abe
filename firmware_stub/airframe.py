"""Nominal airframe parameters as the firmware knows them (Table 1 plus the rotor constants).

The firmware is configured with these, like PX4's CA_* and MPC_* parameters; it never sees the
plant's perturbed values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class Airframe:
    mass: float  # m, kg (Table 1)
    arm: float  # l, m: moment arm of each rotor about the roll and pitch axes (Table 1)
    jxx: float  # kg m^2 (Table 1)
    jyy: float  # kg m^2
    jzz: float  # kg m^2
    g: float  # m/s^2
    ct: float  # c_t, N/(rad/s)^2: rotor thrust coefficient, eq. (12)
    cd: float  # c_d, N m/(rad/s)^2: rotor yaw-drag coefficient, eq. (13)
    omega_max: float  # rad/s: rotor speed at command 1

    @classmethod
    def from_mapping(cls, values: dict) -> Airframe:
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in values]
        if missing:
            raise ValueError(f"airframe is missing {', '.join(missing)}")
        out = {}
        for n in names:
            v = float(values[n])
            if not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"airframe.{n} must be a positive finite number, "
                                 f"got {values[n]!r}")
            out[n] = v
        return cls(**out)

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def rotor_thrust_max(self) -> float:
        """Thrust of one rotor at command 1, N."""
        return self.ct * self.omega_max * self.omega_max

    @property
    def hover_thrust(self) -> float:
        """Total thrust that holds the nominal mass, N."""
        return self.mass * self.g

"""The C core in this process (cffi, ABI mode), for tests that hold it to its Python twin.

- ``load()``: the core built for the host (firmware/build.py) and its ``ffi``, declared from the
  core's own headers (one source of the layouts): every block's struct and functions, e.g.
  ``lib.fw_fxeso_step(obs, pos, accel)`` on ``ffi.new("fw_fxeso *")``. ``load("double")`` is
  the diagnostic double build of the same source (the headers' float read as double).
- ``controller_class(name)``: firmware_stub's FlightControlSystem interface (update, allocated,
  internal_values, reset over signals.StateEstimate / Setpoint / Wrench) run by the C
  controller's table entry; parameter sets and overrides are checked as firmware_stub checks
  them, then handed to the C init as float32.
- ``Core``: the whole statically allocated core (estimator -> controller -> mixer) through
  fw_core.h, and ``CoreEndpoint``: firmware_stub's MAVLink endpoint with that core behind it,
  a drop-in for ``firmware_stub.endpoint.Endpoint`` (in-process flights of the C firmware).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from functools import cache
from typing import ClassVar

import cffi

from firmware_stub import fcs as py_fcs
from firmware_stub.airframe import Airframe
from firmware_stub.endpoint import Endpoint
from firmware_stub.fcs.base import FlightControlSystem
from firmware_stub.signals import Setpoint, StateEstimate, Wrench

from .build import CORE_DIR, host_library

# The headers declared to cffi, in include order.
CDEF_HEADERS = ("fw_core.h", "fw_scalar.h", "fw_differentiators.h", "fw_observers.h",
                "fw_attitude_reference.h", "fw_estimator.h", "fw_mixer.h", "fw_fcs_table.h",
                "fw_fcs4.h")
_INT_DEFINE = re.compile(r"#define\s+(\w+)\s+(-?\d+)\s*(/\*.*\*/)?")
ERR_LEN = 256


def cdef_text(precision: str = "float") -> str:
    """The headers as cffi's cdef reads them: preprocessor lines dropped (with their
    continuations), except integer #defines; in the double build every float is a double."""
    out = []
    for name in CDEF_HEADERS:
        continued = False
        for line in (CORE_DIR / name).read_text().splitlines():
            text = line.strip()
            if continued or text.startswith("#"):
                m = None if continued else _INT_DEFINE.fullmatch(text)
                if m:
                    out.append(f"#define {m.group(1)} {m.group(2)}")
                continued = text.endswith("\\")
                continue
            out.append(line)
    text = "\n".join(out)
    return re.sub(r"\bfloat\b", "double", text) if precision == "double" else text


@cache
def load(precision: str = "float"):
    """(ffi, lib) of the host build of the core ("float", the firmware, or "double"), built or
    taken from the cache."""
    lib_path = host_library(precision)
    ffi = cffi.FFI()
    ffi.cdef(cdef_text(precision))
    return ffi, ffi.dlopen(str(lib_path))


def c_string(ffi, text: str):
    return ffi.new("char[]", text.encode())


def _airframe(ffi, af: Airframe):
    c = ffi.new("fw_airframe *")
    for name, value in af.as_dict().items():
        setattr(c, name, value)
    return c


def table_entry(name: str, precision: str = "float"):
    """The C registry's entry for controller ``name`` (ValueError if the C core has none)."""
    ffi, lib = load(precision)
    entry = lib.fw_fcs_lookup(name.encode())
    if entry == ffi.NULL:
        raise ValueError(f"the C core has no controller {name!r}")
    return entry


def strings(ffi, array, n: int) -> list[str]:
    return [ffi.string(array[i]).decode() for i in range(n)]


class CFlightControlSystem(FlightControlSystem):
    """A firmware_stub controller whose state and laws are the C core's (see controller_class)."""

    precision: ClassVar[str] = "float"

    def __init__(self, airframe: Airframe, dt: float, param_set: str | None = None,
                 overrides: Mapping[str, float] | None = None) -> None:
        super().__init__(airframe, dt, param_set, overrides)
        ffi, _ = load(self.precision)
        real = self.precision
        self._ffi = ffi
        self._entry = table_entry(self.name, self.precision)
        names = strings(ffi, self._entry.param_names, self._entry.n_params)
        self._params = ffi.new(f"{real}[]", [self.params[n] for n in names])
        self._state = ffi.new("fw_fcs_storage *")
        self._est = ffi.new("fw_estimate *")
        self._sp = ffi.new("fw_setpoint *")
        self._out = ffi.new("fw_wrench *")
        self._achieved = ffi.new(f"{real}[4]")
        self._internals = ffi.new(f"{real}[]", max(1, self._entry.n_internals))
        self._est_fields = [f for f, _ in ffi.typeof("fw_estimate").fields]
        self._sp_fields = [f for f, _ in ffi.typeof("fw_setpoint").fields]
        err = ffi.new("char[]", ERR_LEN)
        if self._entry.init(self._state, _airframe(ffi, airframe), dt, self._params, err,
                            ERR_LEN):
            raise ValueError(ffi.string(err).decode())

    def reset(self) -> None:
        self._entry.reset(self._state)

    def update(self, est: StateEstimate, sp: Setpoint, out: Wrench) -> Wrench:
        c_est, c_sp, c_out = self._est, self._sp, self._out
        for f in self._est_fields:
            setattr(c_est, f, getattr(est, f))
        for f in self._sp_fields:
            setattr(c_sp, f, getattr(sp, f))
        self._entry.update(self._state, c_est, c_sp, c_out)
        out.u_z, out.u_phi, out.u_theta, out.u_psi = (c_out.u_z, c_out.u_phi, c_out.u_theta,
                                                      c_out.u_psi)
        return out

    def allocated(self, achieved: list[float]) -> None:
        a = self._achieved
        a[0], a[1], a[2], a[3] = achieved
        self._entry.allocated(self._state, a)

    def internal_values(self, out: list[float]) -> None:
        self._entry.internal_values(self._state, self._internals)
        n = self._entry.n_internals
        out[:n] = self._ffi.unpack(self._internals, n)


@cache
def controller_class(name: str, precision: str = "float") -> type[FlightControlSystem]:
    """firmware_stub's controller ``name`` (its name, parameter sets, default set, internals,
    parameter ranges) with the C core's laws: a drop-in for ``firmware_stub.fcs.lookup(name)``."""
    py = py_fcs.lookup(name)
    return type(f"C{py.__name__}", (CFlightControlSystem,), {
        "name": py.name, "parameter_sets": py.parameter_sets, "default_set": py.default_set,
        "internals": py.internals, "ranges": py.ranges, "precision": precision,
        "__doc__": f"{py.__name__} run by the C core ({precision} build)."})


class Core:
    """The one statically allocated C core, configured like firmware_stub's endpoint. A second
    Core re-initialises the same core: the first one must not be used after it."""

    def __init__(self, airframe: Airframe, controller: str, dt: float,
                 param_set: str | None = None, overrides: Mapping[str, float] | None = None,
                 precision: str = "float") -> None:
        ffi, lib = load(precision)
        real = precision
        self.ffi, self.lib = ffi, lib
        self.core = lib.fw_core_instance()
        items = list((overrides or {}).items())
        names = [c_string(ffi, k) for k, _ in items]
        err = ffi.new("char[]", ERR_LEN)
        rc = lib.fw_core_init(self.core, _airframe(ffi, airframe), controller.encode(), dt,
                              param_set.encode() if param_set else ffi.NULL, len(items),
                              ffi.new("char *[]", names),
                              ffi.new(f"{real}[]", [v for _, v in items]), err, ERR_LEN)
        if rc:
            raise ValueError(ffi.string(err).decode())
        self.fcs = lib.fw_core_fcs(self.core)
        self.motors = ffi.new(f"{real}[4]")
        self.wrench = ffi.new("fw_wrench *")
        self._q = ffi.new(f"{real}[4]")
        self._vec = [ffi.new(f"{real}[3]") for _ in range(3)]
        self._internals = ffi.new(f"{real}[]", max(1, self.fcs.n_internals))

    @property
    def param_names(self) -> list[str]:
        return strings(self.ffi, self.fcs.param_names, self.fcs.n_params)

    @property
    def params(self) -> dict[str, float]:
        values = self.lib.fw_core_params(self.core)
        return {n: values[i] for i, n in enumerate(self.param_names)}

    def set_param(self, name: str, value: float) -> int:
        return self.lib.fw_core_set_param(self.core, name.encode(), value)

    def reset(self) -> None:
        self.lib.fw_core_reset(self.core)

    def origin(self, lat_e7: int, lon_e7: int, alt_mm: int) -> None:
        self.lib.fw_est_origin(self.core, lat_e7, lon_e7, alt_mm)

    def gps(self, lat_e7: int, lon_e7: int, alt_mm: int, vn: int, ve: int, vd: int) -> None:
        self.lib.fw_est_gps(self.core, lat_e7, lon_e7, alt_mm, vn, ve, vd)

    def attitude(self, q) -> None:
        self._q[0:4] = list(q)
        self.lib.fw_est_attitude(self.core, self._q)

    def sensor(self, xgyro: float, ygyro: float, zgyro: float) -> None:
        self.lib.fw_est_sensor(self.core, xgyro, ygyro, zgyro)

    def target(self, pos, vel, acc, yaw: float, yaw_rate: float) -> None:
        p, v, a = self._vec
        p[0:3], v[0:3], a[0:3] = list(pos), list(vel), list(acc)
        self.lib.fw_est_target(self.core, p, v, a, yaw, yaw_rate)

    @property
    def ready(self) -> bool:
        return bool(self.lib.fw_core_ready(self.core))

    def control(self) -> bool:
        """One period; motors in ``self.motors``, the commanded wrench in ``self.wrench``."""
        return bool(self.lib.fw_core_control(self.core, self.motors, self.wrench))

    def internals(self) -> list[float]:
        n = self.lib.fw_core_internals(self.core, self._internals)
        return self.ffi.unpack(self._internals, n)


class _CoreEstimator:
    """The endpoint's estimator calls, fed to the C core's estimator."""

    def __init__(self, core: Core) -> None:
        self.core = core
        self.est = self.sp = None  # the core keeps its own estimate and setpoint

    def on_origin(self, lat_e7: int, lon_e7: int, alt_mm: int) -> None:
        self.core.origin(lat_e7, lon_e7, alt_mm)

    def on_gps(self, msg) -> None:
        self.core.gps(msg.lat, msg.lon, msg.alt, msg.vn, msg.ve, msg.vd)

    def on_attitude(self, msg) -> None:
        self.core.attitude(msg.attitude_quaternion)

    def on_sensor(self, msg) -> None:
        self.core.sensor(msg.xgyro, msg.ygyro, msg.zgyro)

    def on_target(self, msg) -> None:
        self.core.target((msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz),
                         (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate)

    @property
    def ready(self) -> bool:
        return self.core.ready


class _CoreController:
    """The endpoint's controller and mixer calls, in the order it makes them (update, mix,
    allocated, internal_values), answered by one fw_core_control per period; its name, set and
    parameters as the core holds them (float32), which the endpoint reports."""

    def __init__(self, core: Core, name: str, param_set: str, internals) -> None:
        self.core = core
        self.name, self.param_set, self.internals = name, param_set, internals
        self.achieved = None  # the core hands the achieved wrench to its controller itself

    @property
    def params(self) -> dict[str, float]:
        return self.core.params

    def update(self, _est, _sp, out: Wrench) -> Wrench:
        self.core.control()
        w = self.core.wrench
        out.u_z, out.u_phi, out.u_theta, out.u_psi = w.u_z, w.u_phi, w.u_theta, w.u_psi
        return out

    def mix(self, _u_z, _u_phi, _u_theta, _u_psi, out: list) -> list:
        out[0:4] = self.core.ffi.unpack(self.core.motors, 4)
        return out

    def allocated(self, _achieved) -> None:
        pass

    def internal_values(self, out: list) -> None:
        vals = self.core.internals()
        out[:len(vals)] = vals


class CoreEndpoint(Endpoint):
    """firmware_stub's Endpoint (same arguments) whose estimator, controller and mixer are the
    C core's: the MAVLink handling stays Python, every number it answers is the C core's (in
    process: the core's host build links the host's libm, pil-fw in C newlib's)."""

    impl = "c-host"

    def __init__(self, airframe: Airframe, controller: str, dt: float,
                 param_set: str | None = None, overrides: dict | None = None,
                 internals: bool = True, signing_key: bytes | None = None,
                 signing_stamps=None, *, precision: str = "float") -> None:
        super().__init__(airframe, controller, dt, param_set, overrides, internals, signing_key,
                         signing_stamps)
        self.core = Core(airframe, controller, dt, param_set, overrides, precision)
        self.estimator = _CoreEstimator(self.core)
        self.fcs = self.mixer = _CoreController(self.core, self.fcs.name, self.fcs.param_set,
                                                self.fcs.internals)

    def set_param(self, name: str, value: float) -> None:
        """PARAM_SET to the core, which re-initialises its controller (or keeps the value it
        holds when the controller refuses the new one)."""
        if self.core.set_param(name, value) != 0:
            raise ValueError(f"{self.controller}: {name} = {value!r} refused")
        self.overrides[name] = value

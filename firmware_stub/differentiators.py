"""Sliding-mode differentiators of FCS4 (the paper's §3.1.1 and §3.2.2), written as firmware.

* ``REDBTD`` -- the robust-exact-differentiator tracking differentiator of eq. (19): Levant's
  second-order (non-recursive) differentiator. It returns kappa_d, its first and second
  derivative. The gains k0, k1, k2 are not printed (ERRATA 5); Levant's values
  k0 = 2 L^(1/3), k1 = 2.12 L^(2/3), k2 = 1.1 L are used, L bounding |d^3 kappa_d / dt^3|.
* ``SMBF`` -- the sliding-mode based filter of eq. (68): Levant's *filtering* differentiator
  (one filtering order, one differentiation order; ERRATA 10). z_-1 is the filter state (the
  integral of the estimation error), z0 estimates the input, z1 its derivative.

Both take one step per control period (``update(signal)``): explicit Euler, or implicit Euler
with the set-valued sign (``implicit=True``, solved exactly by ``solve_levant2``; no period-2
chatter at any dt); scalar ``math`` arithmetic, no allocation, fixed state. Each state is
initialised from the first sample (z0 = signal, derivatives 0), which is what a firmware does at
arming.
"""

from __future__ import annotations

import math

from .scalar import sign, spow


def solve_levant2(r: float, a: float, b: float, c: float) -> float:
    """The implicit-Euler step of a second-order Levant (sliding-mode) differentiator: for the x
    that solves  x + a [x]^(2/3) + b [x]^(1/3) + c nu = r,  nu in Sign(x) (set-valued: [-1, 1]
    at 0), with a, b, c >= 0 (Acary & Brogliato 2010; Mojallizadeh et al. 2021), returns
    y = [x]^(1/3) (so x = y^3, [x]^(2/3) = y |y|: no further powers needed). Unique for any r:
    x = 0 when |r| <= c (the sign term absorbs the residual: no chattering), otherwise
    |y| > 0 is the root of the increasing convex cubic y^3 + a y^2 + b y = |r| - c, found by
    Newton from an upper bound (monotone, quadratic convergence). No allocation."""
    q = abs(r) - c
    if q <= 0.0:
        return 0.0
    y = math.cbrt(q)  # upper bounds of the root from each term alone
    if a > 0.0:
        t = math.sqrt(q / a)
        if t < y:
            y = t
    if b > 0.0:
        t = q / b
        if t < y:
            y = t
    a2 = 2.0 * a
    for _ in range(12):
        p = ((y + a) * y + b) * y - q
        dy = p / ((3.0 * y + a2) * y + b)
        y -= dy
        if dy <= 1e-10 * y:
            break
    return y if r > 0.0 else -y


class REDBTD:
    """Eq. (19): z0 -> kappa_d, z1 -> d kappa_d/dt, z2 -> d^2 kappa_d/dt^2.

    d z0/dt = k0 [kappa_d - z0]^(2/3) + z1
    d z1/dt = k1 [kappa_d - z0]^(1/3) + z2
    d z2/dt = k2 sign(kappa_d - z0)
    (the print's "kappa^_{d,0}" in the first two lines is z0, ERRATA 5).
    """

    __slots__ = ("dt", "L", "k0", "k1", "k2", "z0", "z1", "z2", "started", "implicit", "ia",
                 "ib", "ic")

    def __init__(self, dt: float, L: float, implicit: bool = False) -> None:
        if not (dt > 0.0 and L > 0.0):
            raise ValueError("REDBTD needs dt > 0 and L > 0")
        self.dt = dt
        self.L = L
        self.implicit = bool(implicit)
        # ERRATA 5: Levant's second-order gains (Levant 2003, non-recursive form).
        self.k0 = 2.0 * math.pow(L, 1.0 / 3.0)
        self.k1 = 2.12 * math.pow(L, 2.0 / 3.0)
        self.k2 = 1.1 * L
        # implicit Euler: coefficients of the scalar equation solved each step (solve_levant2)
        self.ia = dt * self.k0
        self.ib = dt * dt * self.k1
        self.ic = dt * dt * dt * self.k2
        self.z0 = 0.0
        self.z1 = 0.0
        self.z2 = 0.0
        self.started = False

    def reset(self) -> None:
        self.z0 = 0.0
        self.z1 = 0.0
        self.z2 = 0.0
        self.started = False

    def update(self, signal: float) -> float:
        """One step of (19) with the newest sample; returns z0 (z1, z2 are attributes).

        Explicit Euler (default): the step t_k -> t_k+1 driven by the sample at t_k; the state
        after it is returned. Implicit Euler (``implicit``): the step t_k-1 -> t_k with every
        right-hand side at t_k, so the output is the estimate at t_k given the sample at t_k; with
        l = z0 - kappa_d the three lines give l + dt k0 [l]^(2/3) + dt^2 k1 [l]^(1/3)
        + dt^3 k2 nu = z0 + dt z1 + dt^2 z2 - kappa_d, solved exactly (set-valued sign): no
        period-2 chatter at any dt, and it is (19) as dt -> 0."""
        if self.implicit and self.started:
            dt = self.dt
            r = self.z0 + dt * (self.z1 + dt * self.z2) - signal
            y = solve_levant2(r, self.ia, self.ib, self.ic)  # y = [l]^(1/3)
            nu = sign(y) if y != 0.0 else r / self.ic  # in [-1, 1] when l = 0
            self.z2 -= dt * self.k2 * nu  # (19), third line, at t_k
            self.z1 += dt * (-self.k1 * y + self.z2)  # (19), second line
            self.z0 = signal + y * y * y  # (19), first line: z0 = kappa_d + l
            return self.z0
        if not self.started:
            self.z0 = signal
            self.z1 = 0.0
            self.z2 = 0.0
            self.started = True
            return self.z0
        err = signal - self.z0
        dt = self.dt
        dz0 = self.k0 * spow(err, 2.0 / 3.0) + self.z1  # (19), first line
        dz1 = self.k1 * spow(err, 1.0 / 3.0) + self.z2  # (19), second line
        dz2 = self.k2 * sign(err)  # (19), third line
        self.z0 += dt * dz0
        self.z1 += dt * dz1
        self.z2 += dt * dz2
        return self.z0


class SMBF:
    """Eq. (68), Levant's filtering differentiator (ERRATA 10):

    d z_-1/dt = -Theta2 L^(1/3) [z_-1]^(2/3) + z0 - phi
    d z0/dt   = -Theta1 L^(2/3) [z_-1]^(1/3) + z1
    d z1/dt   = -Theta0 L sign(z_-1)

    With e0 = z0 - phi, e1 = z1 - dphi/dt the error system is Levant's homogeneous third-order
    form in (z_-1, e0, e1), finite-time stable when Theta0 L > |d^2 phi/dt^2|; z0 -> phi,
    z1 -> dphi/dt. §4.2's "r = 3" enters nowhere.
    """

    __slots__ = ("dt", "L", "g2", "g1", "g0", "zm1", "z0", "z1", "started", "implicit", "ia",
                 "ib", "ic")

    def __init__(self, dt: float, L: float, theta0: float, theta1: float, theta2: float,
                 implicit: bool = False) -> None:
        if not (dt > 0.0 and L > 0.0):
            raise ValueError("SMBF needs dt > 0 and L > 0")
        self.dt = dt
        self.L = L
        self.implicit = bool(implicit)
        self.g2 = theta2 * math.pow(L, 1.0 / 3.0)
        self.g1 = theta1 * math.pow(L, 2.0 / 3.0)
        self.g0 = theta0 * L
        self.ia = dt * self.g2
        self.ib = dt * dt * self.g1
        self.ic = dt * dt * dt * self.g0
        self.zm1 = 0.0
        self.z0 = 0.0
        self.z1 = 0.0
        self.started = False

    def reset(self) -> None:
        self.zm1 = 0.0
        self.z0 = 0.0
        self.z1 = 0.0
        self.started = False

    def update(self, signal: float) -> float:
        """One step of (68) with the newest sample; returns z1, the derivative estimate.
        Explicit Euler (default) or, with ``implicit``, implicit Euler with the set-valued sign
        (as REDBTD.update): zm1 + dt g2 [zm1]^(2/3) + dt^2 g1 [zm1]^(1/3) + dt^3 g0 nu
        = zm1 + dt (z0 + dt z1 - phi_k)."""
        if not self.started:
            self.zm1 = 0.0
            self.z0 = signal
            self.z1 = 0.0
            self.started = True
            return self.z1
        if self.implicit:
            dt = self.dt
            r = self.zm1 + dt * (self.z0 + dt * self.z1 - signal)
            y = solve_levant2(r, self.ia, self.ib, self.ic)  # y = [z_-1]^(1/3)
            nu = sign(y) if y != 0.0 else r / self.ic
            self.z1 -= dt * self.g0 * nu  # (68), third line, at t_k
            self.z0 += dt * (-self.g1 * y + self.z1)  # (68), second line
            self.zm1 = y * y * y  # (68), first line
            return self.z1
        zm1 = self.zm1
        dt = self.dt
        dzm1 = -self.g2 * spow(zm1, 2.0 / 3.0) + self.z0 - signal  # (68), first line
        dz0 = -self.g1 * spow(zm1, 1.0 / 3.0) + self.z1  # (68), second line
        dz1 = -self.g0 * sign(zm1)  # (68), third line ([z_-1]^0 = sign)
        self.zm1 = zm1 + dt * dzm1
        self.z0 += dt * dz0
        self.z1 += dt * dz1
        return self.z1

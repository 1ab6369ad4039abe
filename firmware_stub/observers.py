"""Disturbance observers of FCS4, one axis each, written as firmware.

* ``FTO`` -- the finite-time observer of the attitude loop, eq. (22), with the printed "?" read as
  Lambda_0 and Lambda_1 (ERRATA 4). On the attitude model (20), eta'' = f + g u + g d, the error
  system (25) is Levant's recursive second-order differentiator: Gamma_0 -> eta', Gamma_1 -> g d
  (the disturbance in acceleration units, rad/s^2), Gamma_2 -> d(g d)/dt. The print says Gamma_2
  estimates d; its own error definitions (23) say Gamma_1.
* ``FXESO`` -- the fixed-time extended state observer of the position loop, eqs. (48)-(49), with
  the left-hand sides read as Gamma_i' (ERRATA 6): Gamma_1 -> P, Gamma_2 -> velocity, Gamma_3 ->
  the lumped disturbance (m/s^2), l_1 = P - Gamma_1, sign() replaced by the sigmoid (49).

Discretisation: ``step(y_k, u)`` takes one period [t_k-1, t_k] with the input u really applied
over it (the flight control system passes the mixer's achieved wrench; feeding the input of the
interval before instead makes every control increment look like a disturbance, which at 25 Hz
closes a fast loop through the observer). Explicit Euler (``advance`` then ``correct``), implicit
Euler with the set-valued sign (FTO, ``implicit=True``) or linearly implicit / predictor-corrector
Euler (FXESO, ``current=2/1``); see docs/fcs4.md, "Discretisation of each block". State is
initialised from the first sample (Gamma_0 = eta', Gamma_1 = P). The bound (52) and the poles
inside fal's linear zone are host-side theory, computed from the gains the autopilot reports
(docs/fcs4.md, "Settling bounds").
"""

from __future__ import annotations

import math

from .differentiators import solve_levant2
from .scalar import clamp, fal, sign, spow


class FTO:
    """Eq. (22), one attitude axis.

    Lambda_0 = -rho1 l^(1/3) [Gamma_0 - eta']^(2/3) + Gamma_1
    Gamma_0' = Lambda_0 + f + g u
    Lambda_1 = -rho2 l^(1/2) [Gamma_1 - Lambda_0]^(1/2) + Gamma_2
    Gamma_1' = Lambda_1
    Gamma_2' = -rho3 l sign(Gamma_2 - Lambda_1)
    ``accel`` is Gamma_0', the observer's estimate of eta'' (ERRATA 13, second reading).
    """

    __slots__ = ("dt", "c0", "c1", "c2", "bound", "g0", "g1", "g2", "lam0", "lam1", "dg2",
                 "accel", "started", "implicit", "c1n", "ia", "ib", "ic")

    def __init__(self, dt: float, rho1: float, rho2: float, rho3: float, l_eta: float,
                 bound: float = 1.0e3, implicit: bool = False) -> None:
        if not (dt > 0.0 and l_eta > 0.0):
            raise ValueError("FTO needs dt > 0 and l_eta > 0")
        self.dt = dt
        self.implicit = bool(implicit)
        self.c0 = rho1 * math.pow(l_eta, 1.0 / 3.0)
        self.c1 = rho2 * math.sqrt(l_eta)
        self.c2 = rho3 * l_eta
        # Non-recursive form of (22): with l = Gamma_0 - eta', Gamma_1 - Lambda_0 = c0 [l]^(2/3),
        # so Lambda_1 - Gamma_2 = -c1 sqrt(c0) [l]^(1/3) and sign(Gamma_2 - Lambda_1) = sign(l).
        self.c1n = self.c1 * math.sqrt(self.c0)
        self.ia = dt * self.c0  # implicit Euler: coefficients for solve_levant2
        self.ib = dt * dt * self.c1n
        self.ic = dt * dt * dt * self.c2
        self.bound = bound  # |Gamma_1|, |Gamma_2| limit (rad/s^2, rad/s^3): a firmware guard
        self.reset()

    def reset(self) -> None:
        self.g0 = 0.0
        self.g1 = 0.0
        self.g2 = 0.0
        self.lam0 = 0.0
        self.lam1 = 0.0
        self.dg2 = 0.0
        self.accel = 0.0
        self.started = False

    def correct(self, rate: float) -> float:
        """Innovation with the newest measured rate eta'_k (rad/s): forms Lambda_0, Lambda_1 of
        (22) from the state at t_k. Returns Gamma_1(t_k), the estimate of g_eta d_eta (rad/s^2)."""
        if not self.started:
            self.g0 = rate
            self.started = True
        self.lam0 = -self.c0 * spow(self.g0 - rate, 2.0 / 3.0) + self.g1  # (22): Lambda_0
        self.lam1 = -self.c1 * spow(self.g1 - self.lam0, 0.5) + self.g2  # (22): Lambda_1
        self.dg2 = -self.c2 * sign(self.g2 - self.lam1)  # (22): Gamma_2'
        return self.g1

    def step(self, rate: float, model_accel: float) -> float:
        """One period ending at t_k: ``model_accel`` = f_eta + g_eta u over [t_k-1, t_k] (the input
        that was applied), ``rate`` = eta'_k. Returns Gamma_1(t_k). Explicit: advance(model_accel)
        then correct(rate), i.e. the Euler step from t_k-1 with the innovation at t_k-1.
        Implicit (``implicit``): the implicit Euler step with every correction at t_k and the sign
        set-valued: l + dt c0 [l]^(2/3) + dt^2 c1 sqrt(c0) [l]^(1/3) + dt^3 c2 nu
        = Gamma_0 + dt (Gamma_1 + model_accel) + dt^2 Gamma_2 - eta'_k, solved exactly
        (solve_levant2). It is (22) as dt -> 0, and has no period-2 chatter at any dt."""
        if not self.started or not self.implicit:
            if self.started:
                self.advance(model_accel)
            return self.correct(rate)
        dt = self.dt
        b = self.bound
        r = self.g0 + dt * (self.g1 + model_accel + dt * self.g2) - rate
        y = solve_levant2(r, self.ia, self.ib, self.ic)  # y = [l]^(1/3)
        nu = sign(y) if y != 0.0 else r / self.ic
        self.dg2 = -self.c2 * nu  # (22): Gamma_2' = -rho3 l sign(Gamma_2 - Lambda_1) at t_k
        self.g2 = clamp(self.g2 + dt * self.dg2, -b, b)
        self.lam1 = self.g2 - self.c1n * y  # (22): Lambda_1 at t_k ([l]^(1/3) = y)
        self.g1 = clamp(self.g1 + dt * self.lam1, -b, b)  # (22): Gamma_1' = Lambda_1
        self.lam0 = self.g1 - self.c0 * y * abs(y)  # (22): Lambda_0 at t_k ([l]^(2/3))
        self.accel = self.lam0 + model_accel  # (22): Gamma_0'
        self.g0 = rate + y * y * y  # Gamma_0 = eta' + l
        return self.g1

    def advance(self, model_accel: float) -> None:
        """Explicit Euler step t_k -> t_k+1 with ``model_accel`` = f_eta + g_eta u_k, the input
        held over the coming interval (rad/s^2)."""
        self.accel = self.lam0 + model_accel  # (22): Gamma_0' = Lambda_0 + f_eta + g_eta u_eta
        dt = self.dt
        b = self.bound
        self.g0 += dt * self.accel
        self.g1 = clamp(self.g1 + dt * self.lam1, -b, b)  # (22): Gamma_1' = Lambda_1
        self.g2 = clamp(self.g2 + dt * self.dg2, -b, b)


def sgmf(x: float, h: float, delta: float | None = None) -> float:
    """Eq. (49): the logistic sigmoid inside |x| <= delta, sign outside. h and delta are both
    left open by the paper; with delta = 1/h (the default) it jumps from tanh(1/2) = 0.46 to 1 at
    |x| = delta, with delta = 6/h it is continuous to within tanh(3) = 0.995."""
    if delta is None:
        delta = 1.0 / h
    if x > delta or x < -delta:
        return sign(x)
    return 2.0 / (1.0 + math.exp(-h * x)) - 1.0


# The linearly implicit FXESO's solve of its innovation (FXESO.implicit_innovation): at most this
# many steps, stopped once a step moves ln l (a relative change of l) by less than the tolerance.
IMPLICIT_ITERATIONS = 40
IMPLICIT_TOLERANCE = 1e-7


class FXESO:
    """Eqs. (48)-(49), one position axis (ERRATA 6):

    l1 = P - Gamma_1
    Gamma_1' = Gamma_2 + rho1 [l1]^a1 + rhobar1 [l1]^b1
    Gamma_2' = Gamma_3 + F + rho2 [l1]^a2 + rhobar2 [l1]^b2
    Gamma_3' = rho3 [l1]^a3 + rhobar3 [l1]^b3 + l_p sgmf(l1)
    a1 = a_bar, a_i = i a_bar - (i-1); b1 = b_bar, b_i = i b_bar - (i-1).
    """

    __slots__ = ("dt", "r1", "r2", "r3", "rb1", "rb2", "rb3", "a1", "a2", "a3", "b1", "b2", "b3",
                 "lp", "h", "delta", "fal_delta", "current", "innov_max", "v_max", "d_max",
                 "g1", "g2", "g3", "c1", "c2", "c3", "started", "k1", "k2", "k3")

    def __init__(self, dt: float, rho: tuple[float, float, float], rhobar: float, a_bar: float,
                 b_bar: float, l_p: float, h: float, innov_max: float = 2.0, v_max: float = 50.0,
                 d_max: float = 50.0, delta: float | None = None, current: int = 0,
                 fal_delta: float = 0.0) -> None:
        if not (dt > 0.0 and h > 0.0):
            raise ValueError("FXESO needs dt > 0 and h > 0")
        if not fal_delta >= 0.0:
            raise ValueError("FXESO needs fal_delta >= 0 (0 = the printed powers)")
        if not (2.0 / 3.0 < a_bar < 1.0 and b_bar > 1.0):
            raise ValueError("FXESO needs 2/3 < a_bar < 1 (so a3 > 0) and b_bar > 1")
        self.dt = dt
        if len(rho) != 3 or not all(r > 0.0 for r in rho):
            raise ValueError(f"FXESO needs three gains rho_1..3 > 0, got {rho!r}")
        self.r1, self.r2, self.r3 = rho  # (48)'s rho_i; §4.2 sets all three equal
        self.rb1 = self.rb2 = self.rb3 = rhobar
        self.a1 = a_bar
        self.a2 = 2.0 * a_bar - 1.0
        self.a3 = 3.0 * a_bar - 2.0
        self.b1 = b_bar
        self.b2 = 2.0 * b_bar - 1.0
        self.b3 = 3.0 * b_bar - 2.0
        self.lp = l_p
        self.h = h
        self.delta = 1.0 / h if delta is None else delta  # (49)'s delta
        self.fal_delta = fal_delta  # m: linear zone of the powers a_i < 1 (0 = as printed)
        # fal's slope delta^(a_i - 1) inside that zone, as fal computes it (none at delta = 0)
        self.k1, self.k2, self.k3 = (math.pow(fal_delta, e - 1.0) if fal_delta > 0.0 else 0.0
                                     for e in (self.a1, self.a2, self.a3))
        self.current = int(current)  # 0 explicit, 1 predictor-corrector, 2 linearly implicit
        self.innov_max = innov_max  # m: innovation gate (firmware guard; inactive in flight)
        self.v_max = v_max
        self.d_max = d_max
        self.reset()

    def reset(self) -> None:
        self.g1 = 0.0
        self.g2 = 0.0
        self.g3 = 0.0
        self.c1 = 0.0
        self.c2 = 0.0
        self.c3 = 0.0
        self.started = False

    def _corrections(self, l1: float) -> None:
        """The correction terms of (48) for the innovation l1; the powers a_i < 1 through fal
        (linear inside |l1| <= fal_delta, docs/fcs4.md, FXESO), the b_i > 1 as printed."""
        d = self.fal_delta
        self.c1 = self.r1 * fal(l1, self.a1, d) + self.rb1 * spow(l1, self.b1)  # (48), line 1
        self.c2 = self.r2 * fal(l1, self.a2, d) + self.rb2 * spow(l1, self.b2)  # (48), line 2
        self.c3 = (self.r3 * fal(l1, self.a3, d) + self.rb3 * spow(l1, self.b3)
                   + self.lp * sgmf(l1, self.h, self.delta))  # (48), line 3, with (49)

    def correct(self, pos: float) -> None:
        """Innovation with the newest measured position P_k (m): forms the correction terms of
        (48) from the state at t_k. Gamma_1..3 (``g1, g2, g3``) are then P^, v^, d^ at t_k."""
        if not self.started:
            self.g1 = pos
            self.started = True
        l1 = clamp(pos - self.g1, -self.innov_max, self.innov_max)  # (48): l1 = P - Gamma_1
        self._corrections(l1)

    def step(self, pos: float, model_accel: float) -> None:
        """One period ending at t_k: the Euler step from t_k-1 with F_p (47) over [t_k-1, t_k]
        (``model_accel``), then the innovation with P_k (advance, then correct)."""
        if self.started and self.current == 2:
            self._step_implicit(pos, model_accel)
            return
        if self.started and self.current:
            # Predictor-corrector ("current") form: the model part of the Euler step first, then
            # the corrections of (48) from the innovation of the newest P_k against the
            # prediction, so Gamma_2, Gamma_3 at t_k have seen P_k (no sample of lag).
            dt = self.dt
            self.g1 += dt * self.g2
            self.g2 += dt * (self.g3 + model_accel)
            self.correct(pos)
            self.g1 += dt * self.c1
            self.g2 = clamp(self.g2 + dt * self.c2, -self.v_max, self.v_max)
            self.g3 = clamp(self.g3 + dt * self.c3, -self.d_max, self.d_max)
            return
        if self.started:
            self.advance(model_accel)
        self.correct(pos)

    def _step_implicit(self, pos: float, model_accel: float) -> None:
        """Linearly implicit Euler of (48) over [t_k-1, t_k]: every right-hand side at t_k,
        Gamma_3 += dt C3(l), Gamma_2 += dt (Gamma_3 + F + C2(l)), Gamma_1 += dt (Gamma_2 + C1(l))
        (new Gamma_3, Gamma_2), so the innovation l = P_k - Gamma_1(t_k) solves
        l + dt C1(l) + dt^2 C2(l) + dt^3 C3(l) = r, r = P_k - (Gamma_1 + dt Gamma_2
        + dt^2 (Gamma_3 + F)), solved by ``implicit_innovation``; as dt -> 0 it is (48).
        On an explicit-Euler plant (the bench's) Gamma_2 then tracks (x_k - x_k-1)/dt = v_k-1,
        the mean velocity over the last interval, as backward Euler does (docs/fcs4.md)."""
        dt = self.dt
        r = clamp(pos - (self.g1 + dt * (self.g2 + dt * (self.g3 + model_accel))),
                  -self.innov_max, self.innov_max)
        a = self.implicit_innovation(abs(r)) if r != 0.0 else 0.0
        l1 = a if r > 0.0 else -a
        self._corrections(l1)
        self.g3 = clamp(self.g3 + dt * self.c3, -self.d_max, self.d_max)  # (48), line 3
        self.g2 = clamp(self.g2 + dt * (self.g3 + model_accel + self.c2), -self.v_max, self.v_max)
        self.g1 += dt * (self.g2 + self.c1)  # (48), line 1

    def implicit_innovation(self, a: float) -> float:
        """The l in (0, a] with l + D(l) = a, D(l) = dt C1(l) + dt^2 C2(l) + dt^3 C3(l) for l > 0
        (D increasing, D(0) = 0; a > 0), bracketed from u = ln l = ln a, where l + D(l) >= a:
        Newton in l while it stays in the bracket, else Newton in ln l, else bisection ((49)'s
        jump at delta, fal's kink). In l the powers a_i < 1 have an infinite slope at 0, and a
        Newton step from l = a lands below 0 once D(a) exceeds a / (1 - a_i): one step, clipped
        to 0, left the innovation uncorrected (with the printed powers, any below about 0.1 mm
        at 25 Hz), where the solution puts nearly all of it into Gamma_3. In ln l each power is
        an exponential, and a step from above moves down by at most 1/a_3 (4.5 at a_bar = 0.74)
        without passing the root."""
        dt = self.dt
        dt2 = dt * dt
        dt3 = dt2 * dt
        d = self.fal_delta
        # the gains and exponents of (48), (49) as locals: this loop is the FCS4 update's
        # largest cost (about 4.5 iterations a call, 3 axes a step)
        r1, r2, r3, rb1, rb2, rb3 = self.r1, self.r2, self.r3, self.rb1, self.rb2, self.rb3
        a1, a2, a3, b1, b2, b3 = self.a1, self.a2, self.a3, self.b1, self.b2, self.b3
        k1, k2, k3 = self.k1, self.k2, self.k3
        lp, h, delta = self.lp, self.h, self.delta
        half_h = 0.5 * h
        exp, log, pow_ = math.exp, math.log, math.pow
        tol = IMPLICIT_TOLERANCE
        u = log(a)
        lo = -math.inf
        hi = u
        for _ in range(IMPLICIT_ITERATIONS):
            x = exp(u)  # > 0 (or 0 below the smallest float)
            # (48)'s powers at l = x: [x]^b_i, and fal(x, a_i, d) (scalar.fal, for x >= 0)
            q1 = rb1 * pow_(x, b1)
            q2 = rb2 * pow_(x, b2)
            q3 = rb3 * pow_(x, b3)
            if x > delta:  # (49): sgmf(x, h, delta) = sign(x) = 1 outside (x >= 0 here)
                sg = 1.0
                ds = 0.0
            else:  # (49): the logistic part; d/du of it x (h/2)(1 - sgmf^2)
                sg = 2.0 / (1.0 + exp(-h * x)) - 1.0
                ds = half_h * (1.0 - sg * sg) * x
            # f = l + D(l) - a, and fp its d/du: each term times its exponent (1 inside fal's
            # linear zone, where the power is a straight line)
            if x > d:
                p1 = r1 * pow_(x, a1)
                p2 = r2 * pow_(x, a2)
                p3 = r3 * pow_(x, a3)
                f = x + dt * (p1 + q1) + dt2 * (p2 + q2) + dt3 * (p3 + q3 + lp * sg) - a
                fp = (x + dt * (a1 * p1 + b1 * q1) + dt2 * (a2 * p2 + b2 * q2)
                      + dt3 * (a3 * p3 + b3 * q3 + lp * ds))
            else:  # fal's linear zone
                p1 = r1 * (x * k1)
                p2 = r2 * (x * k2)
                p3 = r3 * (x * k3)
                f = x + dt * (p1 + q1) + dt2 * (p2 + q2) + dt3 * (p3 + q3 + lp * sg) - a
                fp = (x + dt * (p1 + b1 * q1) + dt2 * (p2 + b2 * q2)
                      + dt3 * (p3 + b3 * q3 + lp * ds))
            if f == 0.0 or fp == 0.0:  # the root, or l below the smallest float (a ~ 1e-300)
                return x
            if f > 0.0:
                hi = u
            else:
                lo = u
            # Newton in l where it stays positive (quadratic where l + D(l) is nearly linear,
            # as inside fal's zone), else in ln l (always inside while lo is -inf), else
            # bisection of the bracket
            q = f / fp
            un = u + log(1.0 - q) if q < 1.0 else -math.inf
            if not lo < un < hi:
                un = u - q
            step = un - u
            if -tol <= step <= tol:
                return exp(un)
            if not lo < un < hi:
                un = 0.5 * (lo + hi)
            u = un
        return math.exp(u)

    def advance(self, model_accel: float) -> None:
        """Explicit Euler step t_k -> t_k+1 with ``model_accel`` = F_p (47) over the coming
        interval (m/s^2)."""
        dt = self.dt
        dg1 = self.g2 + self.c1  # (48): Gamma_1' = Gamma_2 + ...
        dg2 = self.g3 + model_accel + self.c2  # (48): Gamma_2' = Gamma_3 + F_p + ...
        self.g1 += dt * dg1
        self.g2 = clamp(self.g2 + dt * dg2, -self.v_max, self.v_max)
        self.g3 = clamp(self.g3 + dt * self.c3, -self.d_max, self.d_max)  # (48): Gamma_3'

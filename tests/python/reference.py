"""Independent reference model of the inverted pendulum on a cart (IPC plant).

Nothing in here is derived from the FMU: it is a direct transcription of the
equations of motion in the plant specification, integrated with SciPy's DOP853
at rtol = atol = 1e-12.  The force input is a zero-order hold: ``forces[k]``
acts on the interval ``[times[k], times[k+1]]``.

Conventions: theta is measured from upright, positive theta puts the bob
towards +x.  State vector y = [x, x_dot, theta, theta_dot].

Two integrators are provided:

* ``simulate_eq3``: the frictionless closed form (eq. 3 of the paper)
  with no damping of any kind.
* ``simulate``: the general model (mass-matrix form) with pivot damping,
  viscous cart friction and a position-dependent Coulomb level with
  stiction, integrated as a hybrid system (slide +, slide -, stuck) with
  event location on v = 0 (stop) and on |required static force| = level
  (break-away).  Without any Coulomb level it is a plain smooth ODE.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.integrate import solve_ivp

RTOL = 1e-12
ATOL = 1e-12

FRICTION_NONE = 0
FRICTION_PAPER = 1


@dataclass(frozen=True)
class Params:
    cart_mass: float = 2.1
    pendulum_mass: float = 0.65
    pendulum_length: float = 0.3729
    gravity: float = 9.81
    friction_model: int = FRICTION_NONE
    friction_F0: float = 11.1216
    friction_a: float = -2.8256
    friction_b: float = -2.57
    friction_k: float = 32.34
    cart_coulomb_friction: float = 0.0
    cart_viscous_friction: float = 0.0
    pivot_damping: float = 0.0
    x0: float = 0.0
    x_dot0: float = 0.0
    theta0: float = 0.0
    theta_dot0: float = 0.0

    def with_(self, **kw) -> "Params":
        return replace(self, **kw)

    @property
    def y0(self) -> np.ndarray:
        return np.array([self.x0, self.x_dot0, self.theta0, self.theta_dot0], dtype=float)

    @property
    def has_stiction(self) -> bool:
        return self.friction_model == FRICTION_PAPER or self.cart_coulomb_friction != 0.0


def paper_level(p: Params, x):
    """Rail friction level of the paper, Fs(x) = F0 + a cos(kx) + b sin(kx)."""
    kx = p.friction_k * np.asarray(x, dtype=float)
    return p.friction_F0 + p.friction_a * np.cos(kx) + p.friction_b * np.sin(kx)


def friction_level(p: Params, x):
    """Total Coulomb level (N) at cart position x: Fs(x) (paper model) + constant part."""
    level = np.full_like(np.asarray(x, dtype=float), p.cart_coulomb_friction)
    if p.friction_model == FRICTION_PAPER:
        level = level + paper_level(p, x)
    return level if np.ndim(level) else float(level)


def paper_noise(t, amplitude):
    """Deterministic measurement noise of the paper added to x_meas."""
    t = np.asarray(t, dtype=float)
    return amplitude * (np.sin(30.0 * t) + np.sin(50.0 * t) + np.sin(70.0 * t))


def energy(p: Params, x_dot, theta, theta_dot):
    """Mechanical energy (kinetic + potential, zero at pivot height)."""
    M, m, L, g = p.cart_mass, p.pendulum_mass, p.pendulum_length, p.gravity
    x_dot, theta, theta_dot = (np.asarray(a, dtype=float) for a in (x_dot, theta, theta_dot))
    return (0.5 * (M + m) * x_dot**2
            + m * L * np.cos(theta) * x_dot * theta_dot
            + 0.5 * m * L**2 * theta_dot**2
            + m * g * L * np.cos(theta))


def horizontal_momentum(p: Params, x_dot, theta, theta_dot):
    """Total horizontal momentum of cart + bob (conserved when no horizontal force acts)."""
    M, m, L = p.cart_mass, p.pendulum_mass, p.pendulum_length
    return (M + m) * np.asarray(x_dot) + m * L * np.cos(theta) * np.asarray(theta_dot)


# --------------------------------------------------------------------------
# Equations of motion
# --------------------------------------------------------------------------

def eq3_accelerations(p: Params, theta, theta_dot, F):
    """Paper eq. 3 (no friction, no damping): returns (x_ddot, theta_ddot)."""
    M, m, L, g = p.cart_mass, p.pendulum_mass, p.pendulum_length, p.gravity
    s, c = math.sin(theta), math.cos(theta)
    den = M + m * s * s
    x_dd = (F - m * g * c * s + m * L * theta_dot**2 * s) / den
    th_dd = ((M + m) * g * s - m * L * theta_dot**2 * c * s - c * F) / (den * L)
    return x_dd, th_dd


def mass_matrix_accelerations(p: Params, theta, theta_dot, F_cart):
    """Lagrange equations in mass-matrix form.

    (M+m) x'' + m L cos th'' = F_cart + m L th'^2 sin
    m L cos x'' + m L^2 th'' = m g L sin - pivot_damping th'

    ``F_cart`` is the total horizontal force on the cart (input + rail force).
    """
    M, m, L, g = p.cart_mass, p.pendulum_mass, p.pendulum_length, p.gravity
    s, c = math.sin(theta), math.cos(theta)
    a11, a12, a22 = M + m, m * L * c, m * L * L
    r1 = F_cart + m * L * theta_dot**2 * s
    r2 = m * g * L * s - p.pivot_damping * theta_dot
    det = a11 * a22 - a12 * a12
    return (a22 * r1 - a12 * r2) / det, (a11 * r2 - a12 * r1) / det


def required_static_force(p: Params, theta, theta_dot, F):
    """Rail force needed to keep the cart at rest (x'' = 0, x' = 0)."""
    m, L, g = p.pendulum_mass, p.pendulum_length, p.gravity
    s, c = math.sin(theta), math.cos(theta)
    th_dd = (m * g * L * s - p.pivot_damping * theta_dot) / (m * L * L)
    return m * L * c * th_dd - m * L * theta_dot**2 * s - F


# --------------------------------------------------------------------------
# Integrators
# --------------------------------------------------------------------------

def _zoh_runs(times, forces):
    """Yield (k0, k1, F): forces[k] == F for k0 <= k < k1 (maximal runs)."""
    n = len(times) - 1
    k = 0
    while k < n:
        j = k + 1
        while j < n and forces[j] == forces[k]:
            j += 1
        yield k, j, float(forces[k])
        k = j


def _prepare(times, forces):
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or len(times) < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("times must be a strictly increasing 1-D array with >= 2 points")
    forces = np.broadcast_to(np.asarray(forces, dtype=float), (len(times) - 1,)).copy()
    return times, forces


def simulate_eq3(p: Params, times, forces, y0=None, rtol=RTOL, atol=ATOL):
    """Integrate eq. 3 with zero-order-hold force; returns dict of arrays at ``times``."""
    times, forces = _prepare(times, forces)
    y = p.y0 if y0 is None else np.asarray(y0, dtype=float).copy()
    out = np.empty((len(times), 4))
    out[0] = y

    def rhs(_t, s, F):
        x_dd, th_dd = eq3_accelerations(p, s[2], s[3], F)
        return [s[1], x_dd, s[3], th_dd]

    for k0, k1, F in _zoh_runs(times, forces):
        sol = solve_ivp(rhs, (times[k0], times[k1]), y, method="DOP853", rtol=rtol,
                        atol=atol, dense_output=True, args=(F,))
        if not sol.success:
            raise RuntimeError(sol.message)
        if k1 - k0 > 1:
            out[k0 + 1:k1] = sol.sol(times[k0 + 1:k1]).T
        y = sol.y[:, -1].copy()
        out[k1] = y

    return {
        "t": times,
        "x": out[:, 0], "x_dot": out[:, 1], "theta": out[:, 2], "theta_dot": out[:, 3],
        "F_friction": np.zeros(len(times)), "cart_stuck": np.zeros(len(times), dtype=bool),
    }


STUCK = 0  # mode code; +1 / -1 = sliding in that direction; None = no Coulomb level


def simulate(p: Params, times, forces, y0=None, rtol=RTOL, atol=ATOL):
    """General hybrid model with stiction.  Returns dict of arrays at ``times``
    (x, x_dot, theta, theta_dot, F_friction, cart_stuck) plus ``events``:
    a list of (time, kind, new_mode) transitions."""
    times, forces = _prepare(times, forces)
    y = p.y0 if y0 is None else np.asarray(y0, dtype=float).copy()
    cv = p.cart_viscous_friction
    n = len(times)
    out = np.empty((n, 4))
    fric = np.empty(n)
    stuck = np.zeros(n, dtype=bool)
    events = []

    if not p.has_stiction:
        mode = None
    elif y[1] != 0.0:
        mode = 1 if y[1] > 0 else -1
    else:
        mode = STUCK

    def rail_force(mode_, s, F):
        if mode_ is None:
            return -cv * s[1]
        if mode_ == STUCK:
            return required_static_force(p, s[2], s[3], F)
        return -mode_ * friction_level(p, s[0]) - cv * s[1]

    def rhs(_t, s, mode_, F):
        if mode_ == STUCK:
            m, L, g = p.pendulum_mass, p.pendulum_length, p.gravity
            th_dd = (m * g * L * math.sin(s[2]) - p.pivot_damping * s[3]) / (m * L * L)
            return [0.0, 0.0, s[3], th_dd]
        x_dd, th_dd = mass_matrix_accelerations(p, s[2], s[3], F + rail_force(mode_, s, F))
        return [s[1], x_dd, s[3], th_dd]

    def stop_event(_t, s, mode_, F):
        return s[1]

    stop_event.terminal = True

    def breakaway_event(_t, s, mode_, F):
        return friction_level(p, s[0]) - abs(required_static_force(p, s[2], s[3], F))

    breakaway_event.terminal = True
    breakaway_event.direction = -1

    def record(idx, states, mode_, F):
        for i, s in zip(idx, states):
            out[i] = s
            fric[i] = rail_force(mode_, s, F)
            stuck[i] = mode_ == STUCK

    def check_breakaway(t, s, F):
        req = required_static_force(p, s[2], s[3], F)
        if abs(req) > friction_level(p, s[0]):
            new = -1 if req > 0 else 1
            events.append((t, "breakaway", new))
            return new
        return STUCK

    first = True
    for k0, k1, F in _zoh_runs(times, forces):
        t, t_end = times[k0], times[k1]
        if mode == STUCK:
            mode = check_breakaway(t, y, F)
        if first:
            record([0], [y], mode, F)
            first = False
        while True:
            if mode is None:
                evs = None
            elif mode == STUCK:
                evs = [breakaway_event]
            else:
                stop_event.direction = -mode
                evs = [stop_event]
            sol = solve_ivp(rhs, (t, t_end), y, method="DOP853", rtol=rtol, atol=atol,
                            dense_output=True, events=evs, args=(mode, F))
            if not sol.success:
                raise RuntimeError(sol.message)
            t_stop = sol.t[-1]
            sel = [i for i in range(k0 + 1, k1 + 1) if t < times[i] <= t_stop]
            if sel:
                states = sol.sol(times[sel]).T
                if sel[-1] == k1 and sol.status == 0:
                    states[-1] = sol.y[:, -1]
                record(sel, states, mode, F)
            if sol.status != 1:
                y = sol.y[:, -1].copy()
                break
            # an event terminated the integration
            if mode == STUCK:
                t, y = sol.t_events[0][0], sol.y_events[0][0].copy()
                y[1] = 0.0
                req = required_static_force(p, y[2], y[3], F)
                mode = -1 if req > 0 else 1
                events.append((t, "breakaway", mode))
            else:
                t, y = sol.t_events[0][0], sol.y_events[0][0].copy()
                y[1] = 0.0
                req = required_static_force(p, y[2], y[3], F)
                if abs(req) <= friction_level(p, y[0]):
                    mode = STUCK
                    events.append((t, "stop", STUCK))
                else:
                    mode = -1 if req > 0 else 1
                    events.append((t, "reverse", mode))
            if t >= t_end:
                break

    return {
        "t": times,
        "x": out[:, 0], "x_dot": out[:, 1], "theta": out[:, 2], "theta_dot": out[:, 3],
        "F_friction": fric, "cart_stuck": stuck, "events": events,
    }

"""IPC_Controller.fmu alone under fmpy (FMU2Slave).

The control laws are re-implemented here from their definitions in the paper,
written independently of ipc-control:

* the output y = x + L ln(tan th + sec th) (eq. 8) and its derivatives along the
  frictionless model with the cart acceleration v as input (eq. 5):
  f = [x_dot, 0, th', g sin th / L], g = [0, 1, 0, -cos th / L];
  y' = x_dot + L th'/cos th, y'' = tan th (g + L th'^2/cos th),
  y''' = (2/cos^3 - 1/cos) L th'^3 + (3g/cos^2 - 2g) th' (eq. 9-11, the small
  -2 th' tan th v term of y''' neglected), f_z = L_f y''' and g_z = L_g y'''
  (eq. 12-14), computed here with the chain rule from y''' (and checked
  against finite differences of the definitions);
* s = y''' + 3 lambda y'' + 3 lambda^2 y' + lambda^3 y (eq. 22), the smooth
  sign s / sqrt(s^2 + gamma) (eq. 25);
* SMC (eq. 24): v = -(f_z + 3 lambda y''' + 3 lambda^2 y'' + lambda^3 y')/g_z
  + Q sgn(s);
* AFSMC (section 4): v = B^T w(s) + Psi sgn(s) sign(g_z), B' = alpha1 s w
  (eq. 46), Psi' = alpha2 |s| sign(g_z) (eq. 48); w the normalised firing
  strengths of Gaussian sets exp(-((s/s_scale - c)/width)^2), c = -1, 0, 1;
* the force (eq. 28 / 49): F = (M + m sin^2 th) v + m g cos th sin th
  - m L th'^2 sin th.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import FMI2_ERROR, assert_error_logged, expect_fmi_error

INPUTS = ["x", "x_dot", "theta", "theta_dot"]
ADAPTIVE = ["Psi_hat", "B_hat_1", "B_hat_2", "B_hat_3"]
OUTPUTS = ["F", "s", "Psi_hat", "B_hat_1", "B_hat_2", "B_hat_3"]
CENTRES = (-1.0, 0.0, 1.0)
SMC, AFSMC = "SMC", "AFSMC"

# States [x, x_dot, theta, theta_dot] at which the law is compared (all inside
# angle_limit; whether the force saturates is decided by the law below).
STATES = [
    (0.7, 0.0, math.radians(8.0), 0.0),      # the paper's initial state
    (0.1, -0.3, -0.2, 0.5),
    (-0.4, 0.5, 0.05, -0.3),
    (0.02, 0.01, -0.01, 0.02),
    (0.3, -0.2, 0.1, -0.4),
]


# --------------------------------------------------------------------------
# The laws, from the paper
# --------------------------------------------------------------------------

class Law:
    """The controller's parameters (from the FMU's model description start values
    unless overridden) and the laws evaluated with them."""

    NAMES = ["smc_lambda", "smc_Q", "afsmc_lambda", "afsmc_alpha1", "afsmc_alpha2",
             "afsmc_s_scale", "afsmc_width", "afsmc_B0_1", "afsmc_B0_2", "afsmc_B0_3",
             "afsmc_Psi0", "gamma", "cart_mass", "pendulum_mass", "pendulum_length",
             "gravity", "F_max", "angle_limit", "friction_compensation"]

    def __init__(self, controller, **overrides):
        self.p = {n: float(controller.start(n)) for n in self.NAMES}
        self.p.update({k: float(v) for k, v in overrides.items()})

    def __getattr__(self, name):
        try:
            return self.__dict__["p"][name]
        except KeyError:
            raise AttributeError(name) from None

    def terms(self, state):
        """y, y', y'', y''', f_z, g_z."""
        x, xd, th, w = state
        L, g = self.pendulum_length, self.gravity
        c, sn = math.cos(th), math.sin(th)
        y = x + L * math.log(math.tan(th) + 1.0 / c)
        y1 = xd + L * w / c
        y2 = math.tan(th) * (g + L * w * w / c)
        y3 = (2.0 / c**3 - 1.0 / c) * L * w**3 + (3.0 * g / c**2 - 2.0 * g) * w
        # partial derivatives of y''' (it depends on th and th' only)
        dy3_dth = L * w**3 * (6.0 * sn / c**4 - sn / c**2) + 6.0 * g * w * sn / c**3
        dy3_dw = 3.0 * L * w * w * (2.0 / c**3 - 1.0 / c) + 3.0 * g / c**2 - 2.0 * g
        f_z = w * dy3_dth + (g * sn / L) * dy3_dw        # along f
        g_z = (-c / L) * dy3_dw                           # along g
        return y, y1, y2, y3, f_z, g_z

    def lam(self, algorithm):
        return self.smc_lambda if algorithm == SMC else self.afsmc_lambda

    def sliding(self, state, algorithm):
        y, y1, y2, y3, _, _ = self.terms(state)
        lam = self.lam(algorithm)
        return y3 + 3 * lam * y2 + 3 * lam**2 * y1 + lam**3 * y

    def sgn(self, s):
        return s / math.sqrt(s * s + self.gamma)

    def firing(self, s):
        sn = s / self.afsmc_s_scale
        e = [-(((sn - c) / self.afsmc_width) ** 2) for c in CENTRES]
        # common factor exp(max e) taken out so that a large |s| does not underflow all three
        mu = [math.exp(x - max(e)) for x in e]
        total = sum(mu)
        return [m / total for m in mu]

    def force_from_v(self, state, v):
        _, _, th, w = state
        M, m, L, g = self.cart_mass, self.pendulum_mass, self.pendulum_length, self.gravity
        sn, c = math.sin(th), math.cos(th)
        return (M + m * sn * sn) * v + m * g * c * sn - m * L * w * w * sn

    def smc(self, state):
        """(unsaturated force, s)."""
        y, y1, y2, y3, f_z, g_z = self.terms(state)
        lam = self.smc_lambda
        s = self.sliding(state, SMC)
        v = -(f_z + 3 * lam * y3 + 3 * lam**2 * y2 + lam**3 * y1) / g_z + self.smc_Q * self.sgn(s)
        return self.force_from_v(state, v), s

    def afsmc(self, state, B, psi):
        """(unsaturated force, s, w, sign(g_z))."""
        *_, g_z = self.terms(state)
        s = self.sliding(state, AFSMC)
        w = self.firing(s)
        sign_gz = -1.0 if g_z < 0 else 1.0
        v = sum(b * wi for b, wi in zip(B, w)) + psi * self.sgn(s) * sign_gz
        return self.force_from_v(state, v), s, w, sign_gz


def rel_close(a, b, rel=1e-9, floor=1e-12):
    return abs(a - b) <= rel * max(abs(a), abs(b)) + floor


def _lie(phi, field, state, e=1e-6):
    x = np.asarray(state, dtype=float)
    d = np.asarray(field(x))
    return (phi(x + e * d) - phi(x - e * d)) / (2 * e)


def test_python_law_terms_match_their_definitions(controller):
    """Guard for the test's own formulas: y', y'', y''', f_z, g_z are the Lie
    derivatives of y along f (and L_g y = L_g y' = 0), by central differences."""
    law = Law(controller)
    L, g = law.pendulum_length, law.gravity
    f = lambda x: [x[1], 0.0, x[3], g * math.sin(x[2]) / L]
    gv = lambda x: [0.0, 1.0, 0.0, -math.cos(x[2]) / L]
    term = lambda i: (lambda x: law.terms(tuple(x))[i])
    for state in STATES + [(-0.5, 0.8, 0.9, -2.5)]:
        y, y1, y2, y3, f_z, g_z = law.terms(state)
        checks = {
            "y'": (y1, _lie(term(0), f, state)), "L_g y": (0.0, _lie(term(0), gv, state)),
            "y''": (y2, _lie(term(1), f, state)), "L_g y'": (0.0, _lie(term(1), gv, state)),
            "y'''": (y3, _lie(term(2), f, state)),
            "f_z": (f_z, _lie(term(3), f, state)), "g_z": (g_z, _lie(term(3), gv, state)),
        }
        for name, (closed, numeric) in checks.items():
            assert abs(closed - numeric) <= 1e-6 * (1 + abs(numeric)), (name, state, closed, numeric)


# --------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------

def started(new_controller, controller, algorithm=SMC, params=None, name=None):
    inst = new_controller(name=name)
    values = {"algorithm": controller.enum_value("algorithm", algorithm)}
    values.update(params or {})
    inst.slave.setupExperiment(startTime=0.0)
    inst.set(values)
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    return inst


def set_state(inst, state):
    inst.set_reals(INPUTS, state)


def outputs(inst):
    vals = inst.reals(OUTPUTS)
    return dict(zip(OUTPUTS, vals), status=inst.get("status"))


# --------------------------------------------------------------------------
# Direct feedthrough and the SMC law
# --------------------------------------------------------------------------

def test_model_structure_declares_feedthrough(controller):
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in controller.md.outputs}
    for name in ("F", "s", "status"):
        assert deps[name] == sorted(INPUTS), f"{name} depends on {deps[name]}"
    for name in ADAPTIVE:
        assert deps[name] == [], f"{name} should not depend on the inputs directly: {deps[name]}"


@pytest.mark.parametrize("params", [None, {"smc_lambda": 4.5, "smc_Q": 3.0, "gamma": 7.0,
                                           "pendulum_length": 0.41, "cart_mass": 1.7}],
                         ids=["paper-gains", "other-gains"])
def test_smc_force_is_feedthrough_and_follows_eq24_28(new_controller, controller, params):
    law = Law(controller, **(params or {}))
    inst = started(new_controller, controller, SMC, params)
    # after initialisation with the inputs' start values (all 0): y = 0, s = 0, F = 0
    first = outputs(inst)
    assert first["F"] == 0.0 and first["s"] == 0.0 and first["status"] == 0, first
    compared = 0
    for state in STATES:
        set_state(inst, state)          # no doStep: F must follow the inputs at once
        out = outputs(inst)
        F, s = law.smc(state)
        assert rel_close(out["s"], s), f"s at {state}: FMU {out['s']!r}, eq. 22 {s!r}"
        if abs(F) <= law.F_max:
            assert out["status"] == 0, (state, out)
            assert rel_close(out["F"], F), f"F at {state}: FMU {out['F']!r}, eq. 24/28 {F!r}"
            compared += 1
        else:
            assert out["status"] == 1 and abs(out["F"]) == law.F_max, (state, F, out)
    assert compared >= 3, "too few states inside the force limit to check the law"


def test_afsmc_force_at_initial_adaptation(new_controller, controller):
    law = Law(controller)
    inst = started(new_controller, controller, AFSMC)
    B0 = [law.afsmc_B0_1, law.afsmc_B0_2, law.afsmc_B0_3]
    out = outputs(inst)
    assert [out[n] for n in ADAPTIVE] == [law.afsmc_Psi0] + B0, out
    for state in STATES:
        set_state(inst, state)
        out = outputs(inst)
        F, s, _, _ = law.afsmc(state, B0, law.afsmc_Psi0)
        assert rel_close(out["s"], s), (state, out["s"], s)
        assert out["status"] == 0 and rel_close(out["F"], F), f"F at {state}: FMU {out['F']!r}, eq. 49 {F!r}"


def test_smc_step_changes_nothing_but_time(new_controller, controller):
    """SMC has no adaptive state: stepping with held inputs keeps every output."""
    inst = started(new_controller, controller, SMC)
    set_state(inst, STATES[1])
    before = outputs(inst)
    for k in range(20):
        inst.slave.doStep(k * 1e-3, 1e-3)
    assert outputs(inst) == before


# --------------------------------------------------------------------------
# Adaptation (eq. 46, 48) with the inputs held
# --------------------------------------------------------------------------

ADAPT_STATE = (0.3, -0.2, 0.1, -0.4)


@pytest.mark.parametrize("params", [None, {"afsmc_alpha1": 3.0, "afsmc_alpha2": 5.0, "afsmc_s_scale": 7.0,
                                           "afsmc_width": 0.8, "afsmc_Psi0": 0.2, "afsmc_lambda": 3.0}],
                         ids=["paper-gains", "other-gains"])
def test_afsmc_adaptation_with_held_inputs(new_controller, controller, params):
    law = Law(controller, **(params or {}))
    inst = started(new_controller, controller, AFSMC, params)
    set_state(inst, ADAPT_STATE)
    B0 = [law.afsmc_B0_1, law.afsmc_B0_2, law.afsmc_B0_3]
    _, s, w, sign_gz = law.afsmc(ADAPT_STATE, B0, law.afsmc_Psi0)
    assert 0.05 < abs(s / law.afsmc_s_scale) < 2.0 and min(w) > 1e-3, (
        "the state should fire all three sets noticeably", s, w)
    h, n = 1e-3, 200
    for k in range(1, n + 1):
        inst.slave.doStep((k - 1) * h, h)
        if k in (1, 17, n):
            out = outputs(inst)
            psi = law.afsmc_Psi0 + k * h * law.afsmc_alpha2 * abs(s) * sign_gz
            B = [b0 + k * h * law.afsmc_alpha1 * s * wi for b0, wi in zip(B0, w)]
            assert rel_close(out["s"], s), "s changed although the inputs are held"
            assert rel_close(out["Psi_hat"], psi), f"step {k}: Psi_hat {out['Psi_hat']!r}, eq. 48 {psi!r}"
            for i in range(3):
                assert rel_close(out[f"B_hat_{i + 1}"], B[i]), (
                    f"step {k}: B_hat_{i + 1} {out[f'B_hat_{i + 1}']!r}, eq. 46 {B[i]!r}")
            F, *_ = law.afsmc(ADAPT_STATE, B, psi)
            if abs(F) <= law.F_max:
                assert out["status"] == 0 and rel_close(out["F"], F), (k, out["F"], F)
    # the adaptation did something measurable
    assert abs(out["Psi_hat"] - law.afsmc_Psi0) > 1e-3


def test_afsmc_step_size_enters_adaptation(new_controller, controller):
    """One step of 2h adapts as much as two steps of h (inputs held)."""
    a = started(new_controller, controller, AFSMC)
    b = started(new_controller, controller, AFSMC)
    for inst in (a, b):
        set_state(inst, ADAPT_STATE)
    a.slave.doStep(0.0, 2e-3)
    b.slave.doStep(0.0, 1e-3)
    b.slave.doStep(1e-3, 1e-3)
    oa, ob = outputs(a), outputs(b)
    for n in ADAPTIVE:
        assert rel_close(oa[n], ob[n]), (n, oa[n], ob[n])
    assert oa["Psi_hat"] != Law(controller).afsmc_Psi0


# --------------------------------------------------------------------------
# Saturation, out of range, non-finite input
# --------------------------------------------------------------------------

SATURATING_STATE = (0.0, 0.0, 0.7, 30.0)


@pytest.mark.parametrize("algorithm", [SMC, AFSMC])
def test_saturation(new_controller, controller, algorithm):
    law = Law(controller)
    B0 = [law.afsmc_B0_1, law.afsmc_B0_2, law.afsmc_B0_3]
    F = law.smc(SATURATING_STATE)[0] if algorithm == SMC else law.afsmc(SATURATING_STATE, B0, law.afsmc_Psi0)[0]
    assert abs(F) > law.F_max, f"the law asks only {F} N here: pick a harder state"
    inst = started(new_controller, controller, algorithm)
    set_state(inst, SATURATING_STATE)
    out = outputs(inst)
    assert out["status"] == 1, out
    assert out["F"] == math.copysign(law.F_max, F), f"F = {out['F']!r}, law {F!r}, F_max {law.F_max}"


@pytest.mark.parametrize("algorithm", [SMC, AFSMC])
def test_beyond_angle_limit(new_controller, controller, algorithm):
    law = Law(controller)
    assert 1.5 > law.angle_limit
    inst = started(new_controller, controller, algorithm)
    set_state(inst, STATES[1])
    inst.slave.doStep(0.0, 1e-3)
    set_state(inst, (0.1, 0.2, 1.5, -0.3))
    out = outputs(inst)
    assert out["F"] == 0.0 and out["status"] == 2, out
    assert all(math.isfinite(v) for v in inst.reals(OUTPUTS)), out
    frozen = inst.reals(ADAPTIVE)
    for k in range(1, 11):
        inst.slave.doStep(k * 1e-3, 1e-3)
    assert inst.reals(ADAPTIVE) == frozen, "adaptation must be frozen out of range"
    assert outputs(inst)["F"] == 0.0
    # and it comes back when the pendulum is in range again
    set_state(inst, STATES[1])
    assert outputs(inst)["status"] == 0


def test_nan_input_refused(new_controller, controller):
    inst = started(new_controller, controller, AFSMC)
    set_state(inst, STATES[1])
    before = inst.reals(OUTPUTS)
    n_logs = len(inst.logs)
    exc = expect_fmi_error(inst.slave.setReal, [controller.vr("theta")], [float("nan")])
    assert exc.status == FMI2_ERROR
    assert_error_logged(inst, [r"theta.*not a finite number", r"not a finite"], since=n_logs,
                        what="fmi2SetReal(theta = NaN)")
    after = inst.reals(OUTPUTS)
    assert all(math.isfinite(v) for v in after), after
    assert after == before, "a refused fmi2SetReal changed the outputs"
    assert inst.reals(["theta"])[0] == STATES[1][2], "a refused fmi2SetReal changed the input"


# --------------------------------------------------------------------------
# FMU state: get/set and serialize/deserialize with the adaptation running
# --------------------------------------------------------------------------

def drive_inputs(k):
    """A deterministic input sequence (keeps s varying, inside the force limit)."""
    t = k * 1e-3
    return (0.3 * math.cos(2 * t), -0.6 * math.sin(2 * t), 0.1 * math.cos(3 * t), -0.3 * math.sin(3 * t))


def run_steps(inst, k0, k1, h=1e-3):
    rows = []
    for k in range(k0, k1):
        set_state(inst, drive_inputs(k))
        rows.append(inst.reals(OUTPUTS) + [inst.get("status")])
        inst.slave.doStep(k * h, h)
    rows.append(inst.reals(OUTPUTS) + [inst.get("status")])
    return np.array(rows)


def test_state_get_set_and_serialize_continue_identically(new_controller, controller):
    a = started(new_controller, controller, AFSMC)
    run_steps(a, 0, 40)
    saved = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(saved)
    at_save = a.reals(OUTPUTS)
    reference = run_steps(a, 40, 120)
    assert np.ptp(reference[:, OUTPUTS.index("Psi_hat")]) > 1e-4, "the adaptation is not running"

    # same instance, restored
    a.slave.setFMUstate(saved)
    assert a.reals(OUTPUTS) == at_save
    again = run_steps(a, 40, 120)
    assert np.array_equal(again, reference), "set FMU state: the continuation differs"
    a.slave.freeFMUstate(saved)

    # a fresh instance, from the serialized bytes
    b = started(new_controller, controller, SMC)
    state_b = b.slave.deSerializeFMUstate(blob)
    b.slave.setFMUstate(state_b)
    assert b.reals(OUTPUTS) == at_save
    restored = run_steps(b, 40, 120)
    assert np.array_equal(restored, reference), (
        "deserialized FMU state: the continuation differs, max diff "
        f"{np.abs(restored - reference).max():.3e}")
    b.slave.freeFMUstate(state_b)


# --------------------------------------------------------------------------
# io_backend
# --------------------------------------------------------------------------

def test_io_backend_other_than_fmi_refused(new_controller, controller):
    inst = new_controller()
    inst.slave.setString([controller.vr("io_backend")], ["udp://127.0.0.1:9"])
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    n_logs = len(inst.logs)
    expect_fmi_error(inst.slave.exitInitializationMode)
    hit = assert_error_logged(inst, [r"io_backend"], since=n_logs, what="exitInitializationMode")
    assert any("udp://127.0.0.1:9" in r.message for r in hit), [r.message for r in hit]


def test_io_backend_fmi_accepted(new_controller, controller):
    """io_backend = "fmi" set explicitly is the FMI back-end: the law acts on the inputs (F and s
    as eq. 22-28 give them at each state set), the state used is the inputs, and the controller
    is armed without faults."""
    law = Law(controller)
    inst = new_controller()
    inst.slave.setString([controller.vr("io_backend")], ["fmi"])
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    for state in STATES:
        set_state(inst, state)
        out = outputs(inst)
        F, s = law.smc(state)
        assert rel_close(out["s"], s), (state, out["s"], s)
        expected_F = max(-law.F_max, min(law.F_max, F))
        assert rel_close(out["F"], expected_F), (state, out["F"], F)
        assert out["status"] == (0 if abs(F) <= law.F_max else 1), (state, F, out)
        assert inst.reals(["x_used", "x_dot_used", "theta_used", "theta_dot_used"]) == list(state)
    assert inst.get("armed") is True and inst.get("fault_code") == 0

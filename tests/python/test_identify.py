"""Acceptance tests of `ipc identify` (issue 4, "Tests that hide an effect").

Each test hides one catalogue effect in synthetic measurements made with the plant FMU
itself (identify_data.py: IPC_Plant.fmu, closed by IPC_Controller.fmu for the upright
experiments, with the plant's own sensor noise and encoder quantisation), writes them as a
CSV with only what a rig logs (time, theta, x, F: measured angle and position, commanded
force), runs the CLI on that file alone and reads DIR/result.json. The tool must

* name the hidden effect as `cause`,
* report a 95 % interval that contains the hidden value of each of the effect's parameters,
* measure a held-out gain (validation.gain = rmse_nominal / rmse_extended) of at least 2,

and, on data without a hidden effect, report `none`. The tool is never told what was hidden:
the hidden values live only in this file and in the FMU start values of the generator.

The noise realisation of each data set is fixed (noise_seed). An honest 95 % interval misses
the truth for one realisation in twenty, so with other seeds a parameter check can fail by
chance; whether the intervals are honest is measured over many realisations in
ipc-identify/tests/calibration.rs.

Bad CSV files (missing theta column, NaN, rows out of order) must fail with a non-zero exit
status and a message naming the row or column, and leave the output directory untouched.

Environment: IPC_FMU_DIR (default <repo>/target/fmu) for the FMUs, IPC_BIN (default
<repo>/target/release/ipc) for the CLI. Build with `cargo build --release -p ipc-cli`.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import subprocess
import zlib

import numpy as np
import pytest

import identify_data as D

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
IPC_BIN = pathlib.Path(os.environ.get("IPC_BIN", REPO_ROOT / "target" / "release" / "ipc"))

MIN_GAIN = 2.0

#: The hidden effects: catalogue name -> (experiment, plant-FMU start values, the hidden
#: value of each parameter the tool reports for the effect).
#: Magnitudes are those of a real rig, each large enough to matter for a prediction:
HIDDEN = {
    # belt/bearing drag: 5 N s/m, ~1 N at the experiment's 0.2 m/s RMS cart speed
    "cart_viscous_friction": ("closed_loop", {"cart_viscous_friction": 5.0},
                              {"cart_viscous_friction": 5.0}),
    # dry rail friction of 3 N (the paper's rig: ~11 N)
    "cart_coulomb_friction": ("closed_loop", {"cart_coulomb_friction": 3.0},
                              {"cart_coulomb_friction": 3.0}),
    # the paper's curve F0 + a cos(kx) + b sin(kx) at about a third of its level; k is the
    # paper's 32.34 rad/m, which the tool keeps fixed at its nominal value
    "cart_position_friction": ("closed_loop",
                               {"friction_model": 1, "friction_F0": 4.0, "friction_a": -1.5,
                                "friction_b": 1.2, "friction_k": 32.34},
                               {"friction_F0": 4.0, "friction_a": -1.5, "friction_b": 1.2}),
    # the drive delivers 80 % of the commanded force
    "actuator_gain": ("closed_loop", {"actuator_gain": 0.8}, {"actuator_gain": 0.8}),
    # commands below 1.5 N produce no force
    "actuator_deadzone": ("closed_loop", {"actuator_deadzone": 1.5}, {"actuator_deadzone": 1.5}),
    # 10 ms from command to force (drive + fieldbus)
    "input_delay": ("closed_loop", {"input_delay": 0.010}, {"input_delay": 0.010}),
    # 0.5 kg more moving mass than the nominal 2.1 kg (a payload, the belt and motor inertia)
    "cart_mass": ("closed_loop", {"cart_mass": 2.6}, {"cart_mass": 2.6}),
    # pivot damping that costs the free swing ~60 % of its amplitude in 30 s
    "pivot_viscous_damping": ("free_swing", {"pivot_damping": 0.006}, {"pivot_damping": 0.006}),
    # 10 mN m of dry friction at the pivot (bearing + encoder shaft): ~40 % lost in 30 s
    "pivot_coulomb_friction": ("free_swing", {"pivot_coulomb_friction": 0.010},
                               {"pivot_coulomb_friction": 0.010}),
    # the encoder's zero 0.02 rad (1.1 deg) off the vertical
    "theta_sensor_offset": ("free_swing", {"theta_sensor_offset": 0.02}, {"theta_sensor_offset": 0.02}),
    # equivalent length 6 % shorter than the nominal 0.3729 m (mass of the rod)
    "pendulum_length": ("free_swing", {"pendulum_length": 0.35}, {"pendulum_length": 0.35}),
}


def noise_seed(name: str) -> int:
    """A fixed, different sensor-noise realisation per data set."""
    return zlib.crc32(name.encode()) % 100_000 + 1


# --------------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="session")
def ipc_bin() -> pathlib.Path:
    if not IPC_BIN.is_file():
        pytest.fail(f"{IPC_BIN} not found: build it with `cargo build --release -p ipc-cli` "
                    f"(or point IPC_BIN at the binary)", pytrace=False)
    if not D.PLANT_FMU.is_file() or not D.CONTROLLER_FMU.is_file():
        pytest.fail(f"the FMUs are missing in {D.FMU_DIR}: run `cargo run --release -p ipc-cli -- bundle`",
                    pytrace=False)
    return IPC_BIN


@pytest.fixture(scope="session")
def rig(tmp_path_factory):
    r = D.Rig(str(tmp_path_factory.mktemp("identify_rig")))
    yield r
    r.close()


def run_identify(ipc_bin, csv_path, out_dir, *extra):
    return subprocess.run([str(ipc_bin), "identify", str(csv_path), "--out", str(out_dir),
                           "--fmu", str(D.PLANT_FMU), *extra],
                          # A guard against a hang, not a speed test (speed: the identify benchmark).
                          capture_output=True, text=True, timeout=900)


class Identified:
    """Data sets generated and identified once per session: name -> (csv, result.json)."""

    def __init__(self, rig, ipc_bin, root: pathlib.Path):
        self.rig, self.ipc_bin, self.root = rig, ipc_bin, root
        self._cache = {}

    def csv(self, name, experiment, start_values) -> pathlib.Path:
        key = ("csv", name)
        if key not in self._cache:
            rec = D.record(self.rig, experiment, start_values, noise_seed(name))
            if experiment == "closed_loop":
                # The experiment itself must be valid: the pendulum stayed up.
                assert np.max(np.abs(rec["_theta_true"])) < 0.5, f"{name}: the pendulum fell"
            self._cache[key] = D.write_csv(self.root / f"{name}.csv", rec)
        return self._cache[key]

    def result(self, name, experiment, start_values) -> dict:
        key = ("result", name)
        if key not in self._cache:
            path = self.csv(name, experiment, start_values)
            out = self.root / f"out_{name}"
            p = run_identify(self.ipc_bin, path, out)
            assert p.returncode == 0, f"{name}: ipc identify failed ({p.returncode}):\n{p.stdout}\n{p.stderr}"
            with open(out / "result.json") as f:
                self._cache[key] = json.load(f)
        return self._cache[key]


@pytest.fixture(scope="session")
def identified(rig, ipc_bin, tmp_path_factory) -> Identified:
    return Identified(rig, ipc_bin, tmp_path_factory.mktemp("identify_data"))


# --------------------------------------------------------------------------------- helpers

def summary(res: dict) -> str:
    """What the tool found, for failure messages."""
    v = res["validation"]
    lines = [f"cause {res['cause']!r}; validation gain {v['gain']:.3g} "
             f"(rmse {v['rmse_nominal']:.4g} -> {v['rmse_extended']:.4g})"]
    for e in res["effects"]:
        ps = ", ".join(f"{k} = {val:.5g} in [{e['ci95'][k][0]:.5g}, {e['ci95'][k][1]:.5g}]"
                       for k, val in e["parameters"].items())
        lines.append(f"  accepted {e['name']} (gain {e['gain']:.3g}): {ps}")
    for c in res.get("candidates", [])[:6]:
        g = c["gain"]
        lines.append(f"  candidate round {c['round']} {c['name']}: gain {g if g is None else round(g, 3)}, "
                     f"p {c['p_value']:.2g}, significant {c['significant']}")
    return "\n".join(lines)


def check_result_shape(res: dict):
    assert set(res) >= {"cause", "effects", "validation", "fmu_parameters"}, sorted(res)
    assert set(res["validation"]) >= {"rmse_nominal", "rmse_extended", "gain"}, sorted(res["validation"])
    for e in res["effects"]:
        assert set(e) >= {"name", "parameters", "ci95", "gain"}, sorted(e)
    v = res["validation"]
    assert v["gain"] == pytest.approx(v["rmse_nominal"] / v["rmse_extended"], rel=1e-9)


# --------------------------------------------------------------------------------- tests

@pytest.mark.parametrize("effect", list(HIDDEN))
def test_hidden_effect_is_named_and_recovered(identified, effect):
    experiment, start_values, hidden = HIDDEN[effect]
    res = identified.result(effect, experiment, start_values)
    check_result_shape(res)
    problems = []
    if res["cause"] != effect:
        problems.append(f"cause is {res['cause']!r}, the hidden effect is {effect!r}")
    found = next((e for e in res["effects"] if e["name"] == effect), None)
    if found is None:
        problems.append(f"{effect} is not among the accepted effects")
    else:
        for name, true in hidden.items():
            if name not in found["parameters"] or name not in found["ci95"]:
                problems.append(f"{effect}: parameter {name} not reported")
                continue
            value, (lo, hi) = found["parameters"][name], found["ci95"][name]
            if not lo <= value <= hi:
                problems.append(f"{name}: interval [{lo:.5g}, {hi:.5g}] does not contain its own value {value:.5g}")
            if not lo <= true <= hi:
                problems.append(f"{name}: hidden {true:.5g} outside the 95 % interval [{lo:.5g}, {hi:.5g}] "
                                f"(fitted {value:.5g})")
            # The extended model is handed over as FMU start values with the fitted value.
            fmu_value = res["fmu_parameters"].get(name)
            if fmu_value is None or not math.isclose(fmu_value, value, rel_tol=1e-9, abs_tol=1e-12):
                problems.append(f"fmu_parameters[{name!r}] = {fmu_value}, the fit reports {value}")
        if effect == "cart_position_friction" and res["fmu_parameters"].get("friction_model") != 1:
            problems.append(f"fmu_parameters does not switch the paper friction curve on: {res['fmu_parameters']}")
        if experiment == "free_swing" and res["fmu_parameters"].get("cart_fixed") is not True:
            problems.append(f"fmu_parameters does not clamp the cart of a free swing: {res['fmu_parameters']}")
    gain = res["validation"]["gain"]
    if not gain >= MIN_GAIN:
        problems.append(f"validation gain {gain:.3g} < {MIN_GAIN}")
    assert not problems, f"hidden {effect} {hidden}:\n  - " + "\n  - ".join(problems) + "\n" + summary(res)


@pytest.mark.parametrize("experiment", ["closed_loop", "free_swing"])
def test_no_hidden_effect_reports_none(identified, experiment):
    res = identified.result(f"nominal_{experiment}", experiment, {})
    check_result_shape(res)
    assert res["cause"] == "none" and res["effects"] == [], \
        f"nominal plant ({experiment}), false discovery:\n" + summary(res)
    assert res["validation"]["gain"] == pytest.approx(1.0), summary(res)


# ----------------------------------------------------------------------------- bad CSV files

def _good_rows(n=400, h=1e-3):
    """A short, valid free-swing-like record (no FMU needed)."""
    t = np.arange(n) * h
    theta = math.pi - 0.3 * np.cos(5.13 * t)
    return ["time,theta"] + [f"{a!r},{b!r}" for a, b in zip(t.tolist(), theta.tolist())]


def _missing_theta():
    rows = _good_rows()
    rows[0] = "time,angle"
    return rows, ["theta"]


def _nan():
    rows = _good_rows()
    k = 57  # file row 58 (the header is row 1)
    rows[k] = rows[k].split(",")[0] + ",NaN"
    return rows, ["row 58", "theta"]


def _out_of_order():
    rows = _good_rows()
    k = 120  # swap file rows 121 and 122
    rows[k], rows[k + 1] = rows[k + 1], rows[k]
    return rows, [("row 121", "row 122")]


@pytest.mark.parametrize("case", [_missing_theta, _nan, _out_of_order], ids=["missing_theta", "nan", "out_of_order"])
def test_bad_csv_fails_clearly_and_writes_nothing(ipc_bin, tmp_path, case):
    rows, must_name = case()
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(rows) + "\n")
    fresh = tmp_path / "out_new"            # does not exist: must not be created
    existing = tmp_path / "out_existing"    # exists, empty: must stay empty
    existing.mkdir()
    for out in (fresh, existing):
        p = run_identify(ipc_bin, path, out)
        message = p.stdout + p.stderr
        assert p.returncode != 0, f"accepted a bad CSV ({case.__name__}):\n{message}"
        for needle in must_name:
            alternatives = needle if isinstance(needle, tuple) else (needle,)
            assert any(a in message for a in alternatives), \
                f"the message does not name {' or '.join(alternatives)}:\n{message}"
    assert not fresh.exists(), f"created {fresh}: {sorted(os.listdir(fresh))}"
    assert list(existing.iterdir()) == [], f"wrote into {existing}: {sorted(os.listdir(existing))}"


def test_good_csv_of_the_bad_csv_test_is_accepted(ipc_bin, tmp_path):
    """The bad files differ from an accepted file only by their defect."""
    path = tmp_path / "good.csv"
    path.write_text("\n".join(_good_rows()) + "\n")
    p = run_identify(ipc_bin, path, tmp_path / "out", "--horizon", "0.05")
    assert p.returncode == 0, p.stdout + p.stderr
    assert (tmp_path / "out" / "result.json").is_file()

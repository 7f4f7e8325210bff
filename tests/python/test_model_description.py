"""Static checks of IPC_Plant.fmu: validation, interface, capabilities,
units/descriptions, default experiment, start values as seen at run time."""


import numpy as np
import pytest

import fmpy
from fmpy.validation import validate_fmu

from conftest import BOOL_OUTPUTS, REAL_OUTPUTS

# name -> (type, causality, variability, start)  (start None = not checked)
PARAMETERS = {
    "x0": ("Real", 0.0), "x_dot0": ("Real", 0.0), "theta0": ("Real", 0.0),
    "theta_dot0": ("Real", 0.0),
    "cart_mass": ("Real", 2.1), "pendulum_mass": ("Real", 0.65),
    "pendulum_length": ("Real", 0.3729), "gravity": ("Real", 9.81),
    "friction_model": ("Enumeration", 0),
    "friction_F0": ("Real", 11.1216), "friction_a": ("Real", -2.8256),
    "friction_b": ("Real", -2.57), "friction_k": ("Real", 32.34),
    "cart_coulomb_friction": ("Real", 0.0), "cart_viscous_friction": ("Real", 0.0),
    "pivot_damping": ("Real", 0.0),
    "end_stops": ("Boolean", False), "rail_half_length": ("Real", 1.0),
    "end_stop_restitution": ("Real", 0.0),
    "x_noise_amplitude": ("Real", 0.0), "x_noise_std": ("Real", 0.0),
    "theta_noise_std": ("Real", 0.0), "noise_seed": ("Integer", None),
    "x_resolution": ("Real", 0.0), "theta_resolution": ("Real", 0.0),
    "integrator_tolerance": ("Real", 1e-10),
}


def _parse_start(v):
    if v.start is None:
        return None
    if v.type == "Real":
        return float(v.start)
    if v.type in ("Integer", "Enumeration"):
        return int(v.start)
    if v.type == "Boolean":
        return v.start in ("true", "1", True)
    return v.start


def test_validate_fmu_reports_no_problems(plant_fmu):
    problems = validate_fmu(str(plant_fmu))
    assert problems == [], "validate_fmu problems:\n" + "\n".join(problems)


def test_fmi_version_and_capabilities(plant):
    md = plant.md
    assert md.fmiVersion == "2.0"
    cs, me = md.coSimulation, md.modelExchange
    assert cs is not None and me is not None, "the FMU offers Co-Simulation and Model Exchange"
    assert me.modelIdentifier == cs.modelIdentifier, "one library serves both interfaces"
    assert me.canGetAndSetFMUstate is True and me.canSerializeFMUstate is True
    assert cs.canGetAndSetFMUstate is True
    assert cs.canSerializeFMUstate is True
    assert md.guid and md.modelName


def test_binary_for_this_platform(plant):
    import os
    lib = os.path.join(plant.unzipdir, "binaries", fmpy.platform,
                       plant.model_identifier + fmpy.sharedLibraryExtension)
    assert os.path.isfile(lib), f"missing {lib}"


def test_input_and_outputs(plant):
    F = plant.var("F")
    assert (F.type, F.causality, F.variability) == ("Real", "input", "continuous")
    assert float(F.start) == 0.0
    for name in REAL_OUTPUTS:
        v = plant.var(name)
        assert (v.type, v.causality) == ("Real", "output"), name
    for name in BOOL_OUTPUTS:
        v = plant.var(name)
        assert (v.type, v.causality) == ("Boolean", "output"), name
        assert v.variability == "discrete", name
    listed = sorted(u.variable.name for u in plant.md.outputs)
    assert listed == sorted(REAL_OUTPUTS + BOOL_OUTPUTS), "ModelStructure/Outputs"


@pytest.mark.parametrize("name", sorted(PARAMETERS))
def test_parameter_declaration(plant, name):
    vtype, start = PARAMETERS[name]
    v = plant.var(name)
    assert v.type == vtype
    assert v.causality == "parameter"
    assert v.variability == "fixed"
    if start is not None:
        assert _parse_start(v) == start, f"start of {name}: {v.start!r}, expected {start!r}"


def test_friction_model_enumeration_items(plant):
    dt = plant.var("friction_model").declaredType
    assert dt is not None and dt.items, "friction_model needs an enumeration type with items"
    items = {it.name: int(it.value) for it in dt.items}
    assert items.get("none") == 0 and items.get("paper") == 1, items


def test_every_variable_has_description_and_real_unit(plant):
    missing = []
    units = {u.name for u in plant.md.unitDefinitions}
    for v in plant.md.modelVariables:
        if not (v.description and v.description.strip()):
            missing.append(f"{v.name}: no description")
        if v.type == "Real":
            unit = v.unit or (v.declaredType.unit if v.declaredType else None)
            if not unit:
                missing.append(f"{v.name}: no unit")
            elif units and unit not in units:
                missing.append(f"{v.name}: unit {unit!r} not in UnitDefinitions")
    assert not missing, "\n".join(missing)


def test_value_references_unique_per_type(plant):
    seen = {}
    for v in plant.md.modelVariables:
        key = (v.type if v.type != "Enumeration" else "Integer", v.valueReference)
        assert key not in seen, f"{v.name} and {seen[key]} share value reference {key}"
        seen[key] = v.name


def test_start_values_are_applied(new_instance, plant):
    """After initialisation with defaults every parameter reads back its start value."""
    inst = new_instance()
    inst.initialize()
    for name in PARAMETERS:
        v = plant.var(name)
        expected = _parse_start(v)
        if expected is None:
            continue
        got = inst.get(name)
        assert got == expected, f"{name}: get -> {got!r}, start {expected!r}"
    assert inst.get("F") == 0.0
    (x, x_dot, theta, theta_dot, x_meas, theta_meas, F_fric, F_drive), (stuck,) = inst.outputs()
    assert (x, x_dot, theta, theta_dot, x_meas, theta_meas, F_fric, F_drive) == (0, 0, 0, 0, 0, 0, 0, 0)
    assert stuck is False


def test_simulate_fmu_default_experiment(plant_fmu, plant):
    de = plant.md.defaultExperiment
    assert de is not None and de.stopTime is not None, "modelDescription needs a DefaultExperiment"
    result = fmpy.simulate_fmu(str(plant_fmu))
    names = result.dtype.names
    assert "time" in names
    for out in REAL_OUTPUTS + BOOL_OUTPUTS:
        assert out in names, f"{out} not recorded by simulate_fmu"
    t = result["time"]
    assert len(t) > 2
    assert t[0] == pytest.approx(float(de.startTime or 0.0))
    assert t[-1] == pytest.approx(float(de.stopTime))
    for out in REAL_OUTPUTS:
        assert np.all(np.isfinite(result[out])), out

"""IPC_ClosedLoop.ssp: its structure against SSP 1.0 and the FMUs, and the two
SSP masters at hand, fmpy (fmpy.ssp.simulation.simulate_ssp) and libcosim
(libcosimpy CosimExecution.from_ssp_file).

What the masters do (see also ipc-cli/src/ssp.rs):

* fmpy validates the SSD and the bound .ssv against the SSP 1.0 schemas but
  applies no ParameterBinding; a case is selected with
  ``parameter_set=read_ssv(...)``, as the README snippet does (run here as
  written).  It passes Enumeration values through int(), so the .ssv files
  hold them as ssv:Integer with the item in the description.  Its master
  is a Jacobi scheme whose connectors start at 0.0 (conftest.ClosedLoop scheme
  "fmpy_ssp"): the force on [t_k, t_k+1] comes from the plant output at t_k-1,
  and is 0 on the first two steps.  Its SSP runs are compared bit for bit with
  that scheme wired by hand, and the scheme's difference to the zero-delay loop
  of ipc_sim::closed_loop is quantified (first order in the step).
* libcosim applies only the first binding of each component (the SSD's inline
  copy of the default set), takes the step from the OSP annotation, ignores FMI
  Enumeration variables, and aborts on ssc:/ssv:Enumeration.  Its master is a
  Jacobi scheme with an initial output transfer (scheme "libcosim").
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from lxml import etree

import fmpy.ssp.ssd as fssd
from fmpy.ssp.simulation import simulate_ssp

import test_closed_loop as CL
from conftest import NS_SSC, NS_SSD, NS_SSV, REPO_ROOT, SENSOR_WIRING, SSP_NS, ClosedLoop

NS_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
FMU_TYPE = "application/x-fmu-sharedlibrary"
COMPONENT_FMUS = {"plant": "IPC_Plant.fmu", "controller": "IPC_Controller.fmu"}
DEFAULT_SET = "nominal_SMC"
STATE = ["x", "x_dot", "theta", "theta_dot"]
RECORDED = {  # simulate_ssp column -> conftest trace column
    "plant.x": "x", "plant.x_dot": "x_dot", "plant.theta": "theta", "plant.theta_dot": "theta_dot",
    "plant.x_meas": "x_meas", "plant.theta_meas": "theta_meas",
    "controller.F": "F", "controller.s": "s", "controller.Psi_hat": "Psi_hat", "controller.status": "status",
}
TYPE_TAGS = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String",
             "Enumeration": "Enumeration"}
KIND_OF_CAUSALITY = {"input": "input", "output": "output", "parameter": "parameter",
                     "calculatedParameter": "calculatedParameter"}


# --------------------------------------------------------------------------
# Fixtures
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ssd(closed_loop_ssp):
    with zipfile.ZipFile(closed_loop_ssp) as z:
        return etree.fromstring(z.read("SystemStructure.ssd"))


@pytest.fixture(scope="module")
def infos(plant_slave, controller):
    return {"plant": plant_slave, "controller": controller}


@pytest.fixture(scope="module")
def fmpy_ssp_runs(closed_loop_ssp, ssp_parameter_sets):
    cache = {}

    def run(name):
        if name not in cache:
            cache[name] = simulate_ssp(str(closed_loop_ssp), start_time=0.0, stop_time=CL.STOP,
                                       step_size=CL.STEP,
                                       parameter_set=fssd.read_ssv(str(closed_loop_ssp),
                                                                   resource=ssp_parameter_sets[name].resource))
        return cache[name]

    return run


def components(ssd):
    return {c.get("name"): c for c in ssd.findall("ssd:System/ssd:Elements/ssd:Component", SSP_NS)}


def value_element(param):
    typed = [c for c in param if isinstance(c.tag, str)]
    assert len(typed) == 1
    return typed[0].tag.split("}")[1], typed[0]


# --------------------------------------------------------------------------
# Structure
# --------------------------------------------------------------------------

def test_archive_layout(closed_loop_ssp, plant_fmu, controller_fmu, ssp_parameter_sets):
    with zipfile.ZipFile(closed_loop_ssp) as z:
        names = set(z.namelist())
        assert "SystemStructure.ssd" in names, sorted(names)
        for comp, fmu in COMPONENT_FMUS.items():
            src = {"plant": plant_fmu, "controller": controller_fmu}[comp]
            assert z.read(f"resources/{fmu}") == src.read_bytes(), f"resources/{fmu} differs from {src}"
        ssv = {n for n in names if n.endswith(".ssv")}
    assert ssv == {f"resources/{n}.ssv" for n in ssp_parameter_sets}
    # one set per case and algorithm, both algorithms for every case
    cases = {}
    for name, ps in ssp_parameter_sets.items():
        case, alg = name.rsplit("_", 1)
        assert alg in CL.ALGORITHMS, name
        assert ps.resource == f"resources/{name}.ssv"
        assert ps.get("controller", "algorithm").value == alg, f"{name} sets algorithm {ps.get('controller', 'algorithm')}"
        cases.setdefault(case, set()).add(alg)
    assert all(a == set(CL.ALGORITHMS) for a in cases.values()), cases
    assert set(CL.PAPER_CASES) <= set(cases), cases


def test_ssd_and_ssv_validate_against_the_ssp_1_0_schemas(closed_loop_ssp, ssd, ssp_parameter_sets):
    fssd.read_ssd(str(closed_loop_ssp), validate=True)          # raises with the schema errors
    for name, ps in ssp_parameter_sets.items():
        fssd.read_ssv(str(closed_loop_ssp), resource=ps.resource, validate=True)
    # the inline parameter sets of the SSD, against the ssv schema too
    schema = etree.XMLSchema(file=os.path.join(os.path.dirname(fssd.__file__), "schema",
                                               "SystemStructureParameterValues.xsd"))
    inline = ssd.findall(".//ssd:ParameterValues/ssv:ParameterSet", SSP_NS)
    assert inline, "no inline parameter set in the SSD"
    for ps in inline:
        assert schema.validate(etree.ElementTree(ps)), schema.error_log


def test_namespaces_and_prefixes(ssd, closed_loop_ssp, ssp_parameter_sets):
    assert ssd.tag == f"{{{NS_SSD}}}SystemStructureDescription" and ssd.get("version") == "1.0"
    # libcosim matches the conventional prefixes literally
    assert {k: v for k, v in ssd.nsmap.items() if k in ("ssd", "ssc", "ssv")} == SSP_NS
    allowed = {NS_SSD, NS_SSC, NS_SSV, NS_OSP}
    stray = {e.tag for e in ssd.iter() if isinstance(e.tag, str) and e.tag.split("}")[0][1:] not in allowed}
    assert not stray, stray
    # ssc types are in ssc, the connectors and structure in ssd, values in ssv
    for conn in ssd.iter(f"{{{NS_SSD}}}Connector"):
        (t,) = [c for c in conn if isinstance(c.tag, str)]
        assert t.tag.startswith(f"{{{NS_SSC}}}"), t.tag
    with zipfile.ZipFile(closed_loop_ssp) as z:
        for ps in ssp_parameter_sets.values():
            root = etree.fromstring(z.read(ps.resource))
            assert root.tag == f"{{{NS_SSV}}}ParameterSet" and root.get("version") == "1.0"
            assert root.nsmap.get("ssv") == NS_SSV and root.nsmap.get("ssc") == NS_SSC


def test_components_and_connectors_match_the_fmus(ssd, infos):
    comps = components(ssd)
    assert set(comps) == set(COMPONENT_FMUS), sorted(comps)
    declared_units = {}
    for u in ssd.findall("ssd:Units/ssc:Unit", SSP_NS):
        base = u.find("ssc:BaseUnit", SSP_NS)
        declared_units[u.get("name")] = {k: int(v) for k, v in base.attrib.items() if k not in ("factor", "offset")}
    for name, comp in comps.items():
        info = infos[name]
        assert comp.get("type") == FMU_TYPE and comp.get("source") == f"resources/{COMPONENT_FMUS[name]}"
        fmu_units = {u.name: {k: getattr(u.baseUnit, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                              if u.baseUnit is not None and getattr(u.baseUnit, k)}
                     for u in info.md.unitDefinitions}
        seen = set()
        for conn in comp.findall("ssd:Connectors/ssd:Connector", SSP_NS):
            cname, kind = conn.get("name"), conn.get("kind")
            v = info.var(cname)
            assert kind == KIND_OF_CAUSALITY[v.causality], f"{name}.{cname}: kind {kind}, causality {v.causality}"
            (t,) = [c for c in conn if isinstance(c.tag, str)]
            tag = t.tag.split("}")[1]
            assert tag == TYPE_TAGS[v.type], f"{name}.{cname}: connector {tag}, FMU {v.type}"
            assert t.get("unit") == v.unit, f"{name}.{cname}: unit {t.get('unit')}, FMU {v.unit}"
            if v.unit is not None:
                assert declared_units.get(v.unit) == fmu_units[v.unit], (v.unit, declared_units.get(v.unit))
            seen.add(cname)
        for v in info.md.modelVariables:
            if v.causality in KIND_OF_CAUSALITY and v.type != "Enumeration":
                assert v.name in seen, f"{name}.{v.name} ({v.causality}) has no connector"
            if v.type == "Enumeration":
                # ssc:Enumeration would be the type; libcosim aborts on it (see below)
                assert v.name not in seen


def test_connections_are_the_closed_loop(ssd):
    comps = components(ssd)
    kinds = {(c, k.get("name")): k.get("kind") for c, el in comps.items()
             for k in el.findall("ssd:Connectors/ssd:Connector", SSP_NS)}
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in ssd.findall("ssd:System/ssd:Connections/ssd:Connection", SSP_NS)]
    expected = {("plant", o, "controller", i) for o, i in SENSOR_WIRING} | {("controller", "F", "plant", "F")}
    assert len(conns) == len(set(conns)) and set(conns) == expected, conns
    for a, ac, b, bc in conns:
        assert kinds[(a, ac)] == "output" and kinds[(b, bc)] == "input", (a, ac, b, bc)


def test_default_experiment(ssd):
    de = ssd.find("ssd:DefaultExperiment", SSP_NS)
    assert float(de.get("startTime")) == 0.0 and float(de.get("stopTime")) == CL.STOP
    ann = de.findall("ssd:Annotations/ssc:Annotation", SSP_NS)
    osp = [a for a in ann if a.get("type") == "com.opensimulationplatform"]
    assert len(osp) == 1
    fixed = osp[0].find(f"{{{NS_OSP}}}Algorithm/{{{NS_OSP}}}FixedStepAlgorithm")
    assert float(fixed.get("baseStepSize")) == CL.STEP


def test_default_binding_is_nominal_smc(ssd, infos, ssp_parameter_sets):
    system_bindings = ssd.findall("ssd:System/ssd:ParameterBindings/ssd:ParameterBinding", SSP_NS)
    assert [(b.get("source"), b.get("type", "application/x-ssp-parameter-set")) for b in system_bindings] == [
        (f"resources/{DEFAULT_SET}.ssv", "application/x-ssp-parameter-set")]
    default = ssp_parameter_sets[DEFAULT_SET]
    for name, comp in components(ssd).items():
        bindings = comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", SSP_NS)
        inline = {}
        for b in bindings:
            assert b.get("source") is None
            for p in b.findall("ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/ssv:Parameter", SSP_NS):
                tag, el = value_element(p)
                assert tag != "Enumeration", f"{name}: ssv:Enumeration in a component binding (libcosim aborts)"
                inline[p.get("name")] = {"Real": float, "Integer": int}[tag](el.get("value"))
        want = default.for_component(name)
        for var, value in want.items():
            p = default.get(name, var)
            if p.type == "Enumeration":
                # not in the inline copy: must be the FMU's start value for libcosim to run the default set
                assert var not in inline and int(infos[name].start(var)) == value, (name, var, value)
            else:
                assert inline.get(var) == value, f"{name}.{var}: inline {inline.get(var)!r}, {DEFAULT_SET}.ssv {value!r}"
        assert set(inline) <= set(want), (name, inline, want)


def test_parameter_sets_address_fmu_parameters(ssp_parameter_sets, infos):
    for ps in ssp_parameter_sets.values():
        seen = set()
        for p in ps.parameters:
            assert p.component in infos, f"{ps.name}: unknown component {p.component}"
            assert (p.component, p.variable) not in seen, f"{ps.name}: {p.component}.{p.variable} twice"
            seen.add((p.component, p.variable))
            v = infos[p.component].var(p.variable)
            assert v.causality in ("parameter", "input"), (ps.name, p)
            assert p.type == TYPE_TAGS[v.type], f"{ps.name}: {p.component}.{p.variable} is {p.type}, FMU {v.type}"
            if p.type == "Real":
                assert p.unit == v.unit and math.isfinite(p.value), (ps.name, p, v.unit)
            if p.type == "Enumeration":
                assert p.enumeration == v.declaredType.name, (ps.name, p)
                fmu_items = {i.name: int(i.value) for i in v.declaredType.items}
                assert ps.enumerations[p.enumeration] == fmu_items, (ps.name, ps.enumerations)
                assert p.value in fmu_items


# --------------------------------------------------------------------------
# fmpy
# --------------------------------------------------------------------------

def test_fmpy_applies_no_parameter_binding(closed_loop_ssp, ssp_parameter_sets):
    """Without parameter_set the run starts from the FMUs' start values (theta0 = 0),
    not from the bound default set (theta0 = 8 deg)."""
    assert ssp_parameter_sets[DEFAULT_SET].for_component("plant")["theta0"] != 0.0
    r = simulate_ssp(str(closed_loop_ssp), stop_time=0.05, step_size=CL.STEP)
    assert np.all(r["plant.theta"] == 0.0) and np.all(r["plant.x"] == 0.0)


def test_fmpy_reads_each_set_as_conftest_does(closed_loop_ssp, ssp_parameter_sets):
    """fmpy's own read_ssv gives, for every set, the values FMI sets (the enumeration items
    as their integers), so simulate_ssp can apply it as read."""
    for name, ps in ssp_parameter_sets.items():
        read = fssd.read_ssv(str(closed_loop_ssp), resource=ps.resource)
        got = {p.name: (p.type, p.value) for p in read.parameters}
        want = {q.name: (q.type, q.value) for q in ps.fmpy_parameter_set().parameters}
        assert got == want, name
        item = name.rsplit("_", 1)[1]
        assert got["controller.algorithm"] == ("Integer", str(ps.enumerations["Algorithm"][item])), got


def readme_snippet():
    """The python block of the README's "Masters tried" section."""
    text = (REPO_ROOT / "README.md").read_text()
    section = text.split("\n## Masters tried\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1, "the README's Masters tried section should have one python block"
    return blocks[0]


def test_readme_snippet_runs_as_written(closed_loop_ssp, fmpy_ssp_runs, monkeypatch, capsys):
    code = readme_snippet()
    default_path = "target/fmu/IPC_ClosedLoop.ssp"
    assert default_path in code
    monkeypatch.chdir(REPO_ROOT)
    if closed_loop_ssp.resolve() != (REPO_ROOT / default_path).resolve():
        code = code.replace(default_path, str(closed_loop_ssp))  # IPC_FMU_DIR points elsewhere
    namespace = {}
    exec(compile(code, "README.md (Masters tried)", "exec"), namespace)
    result = namespace["result"]
    # it ran the default set: from theta0 = 8 deg (fmpy's first row holds the outputs after the
    # first step, with theta_dot(0) = 0), and exactly as the run with that set here
    assert result["plant.theta"][0] == pytest.approx(math.radians(8.0), abs=1e-4)
    assert np.array_equal(result["plant.theta"], fmpy_ssp_runs(DEFAULT_SET)["plant.theta"])
    assert capsys.readouterr().out.strip(), "the snippet prints its result"


def all_sets():
    # every case x algorithm in the SSP (read at collection time, the fixture is not available then)
    from conftest import _fmu_path, SSP_NAME, read_ssp_parameter_sets
    path = _fmu_path().parent / SSP_NAME
    return sorted(read_ssp_parameter_sets(path)) if path.is_file() else [DEFAULT_SET]


@pytest.mark.parametrize("name", all_sets())
def test_fmpy_ssp_run_is_its_scheme_wired_by_hand(fmpy_ssp_runs, loop_runs, name):
    r = fmpy_ssp_runs(name)
    by_hand = loop_runs(name, "fmpy_ssp")
    assert len(r) == len(by_hand.t), (len(r), len(by_hand.t))
    assert np.array_equal(r["time"], by_hand.t)
    diffs = {col: float(np.abs(r[col] - by_hand[mine]).max()) for col, mine in RECORDED.items()}
    bad = {c: d for c, d in diffs.items() if not d == 0.0}
    assert not bad, f"{name}: fmpy's SSP run differs from its scheme wired by hand: {bad}"
    # the force applied on each step is the connector value after the previous step
    assert np.array_equal(r["plant.F"][:-1], by_hand.F_applied[1:])
    assert by_hand.F_applied[0] == 0.0 and by_hand.F_applied[1] == 0.0


@pytest.mark.parametrize("name", CL.PAPER_RUNS)
def test_fmpy_ssp_scheme_against_zero_delay_loop(fmpy_ssp_runs, loop_runs, name, record_property):
    """Same physics through fmpy's one-step-delay scheme: the pendulum stays up and
    settles (or oscillates within the band) as in the zero-delay loop; the two
    differ by the delay."""
    r, z = fmpy_ssp_runs(name), loop_runs(name)
    # fmpy's row k holds the state at t_k+1 = (k+1) h
    n = len(z.t) - 1
    d = {s: float(np.abs(r[f"plant.{s}"][:n] - z[s][1:]).max()) for s in STATE}
    record_property("max_diff_vs_zero_delay", d)
    assert d["theta"] > 0.0, f"{name}: no difference at all -- has fmpy's scheme changed?"
    assert np.abs(r["plant.theta"]).max() < math.pi / 2
    late = r["time"] >= CL.STOP - CL.LATE - 1e-9
    th, x = np.abs(r["plant.theta"][late]).max(), np.abs(r["plant.x"][late]).max()
    if name in CL.OSCILLATING:
        band_th, band_x = CL.OSCILLATING[name]
        assert th < band_th and x < band_x and not (th < CL.SETTLED_THETA and x < CL.SETTLED_X), (name, th, x)
    else:
        assert th < CL.SETTLED_THETA and x < CL.SETTLED_X, (name, th, x)
        assert d["theta"] < CL.SETTLED_THETA, f"{name}: schemes differ by {d['theta']:.3e} rad"


def test_scheme_difference_is_first_order_in_the_step(plant_slave, controller, ssp_parameter_sets):
    """The fmpy-SSP scheme minus the zero-delay loop halves when the step halves:
    the difference is the scheme's one-step delay, nothing else."""
    loop = ClosedLoop(plant_slave, controller)
    ps = ssp_parameter_sets[DEFAULT_SET]
    diffs = []
    for h in (2e-3, 1e-3, 5e-4):
        z = loop.run(ps, "zero_delay", stop_time=3.0, h=h)
        f = loop.run(ps, "fmpy_ssp", stop_time=3.0, h=h)
        n = len(z.t) - 1
        diffs.append(np.abs(f.theta[:n] - z.theta[1:]).max())
    ratios = [diffs[0] / diffs[1], diffs[1] / diffs[2]]
    assert all(1.7 < q < 2.3 for q in ratios), f"max |dtheta| {diffs}, ratios {ratios}"


# --------------------------------------------------------------------------
# libcosim
# --------------------------------------------------------------------------

from libcosimpy._internal import get_last_error_message  # noqa: E402
from libcosimpy.CosimEnums import CosimErrorCode, CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

WARNING_RE = re.compile(r"^\[[^\]]*\] \[[^\]]*\] \[(warning|error|fatal)\]\s*(.*)$", re.MULTILINE)
ENUM_IGNORED_RE = re.compile(r"Enumeration variable type not supported, variable with name (\S+) will be ignored")
DROPPED_RE = re.compile(r"SSP parameter set (\S+): .*No such variable: (\w+):(\w+)")


@pytest.fixture(scope="module", autouse=True)
def _libcosim_log_level():
    log_output_level(CosimLogLevel.WARNING)
    yield


def libcosim_run(path, observe, stop_ns=None):
    ex = CosimExecution.from_ssp_file(str(path))
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    vrs = {c: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for c, i in idx.items()}
    ts = CosimObserver.create_time_series()
    assert ex.add_observer(ts), get_last_error_message()
    for comp, name in observe:
        assert ts.start_time_series(idx[comp], vrs[comp][name], CosimVariableType.REAL), get_last_error_message()
    if stop_ns is not None:
        assert ex.simulate_until(stop_ns), get_last_error_message()
    status = ex.status()
    assert CosimErrorCode(status.error_code) == CosimErrorCode.SUCCESS, get_last_error_message()
    out = {}
    if stop_ns is not None:
        n = None
        for comp, name in observe:
            t_ns, steps, values = ts.time_series_real_samples(idx[comp], vrs[comp][name], from_step=1,
                                                              sample_count=10**5)
            out[(comp, name)] = np.asarray(values, dtype=float)
            out["t_ns"] = np.asarray(t_ns, dtype=np.int64)
            out["steps"] = np.asarray(steps, dtype=np.int64)
    out["current_time"] = status.current_time
    out["variables"] = vrs
    del ts, ex
    return out


def test_libcosim_runs_the_default_set_of_the_ssp(closed_loop_ssp, ssd, loop_runs, fmpy_ssp_runs, capfd,
                                                 infos, record_property):
    capfd.readouterr()
    observe = [("plant", s) for s in STATE] + [("controller", "F"), ("controller", "s")]
    stop_ns = int(round(float(ssd.find("ssd:DefaultExperiment", SSP_NS).get("stopTime")) * 1e9))
    run = libcosim_run(closed_loop_ssp, observe, stop_ns)
    log = capfd.readouterr().out

    # what libcosim complained about: exactly the Enumeration variables it drops
    problems = [(lvl, msg.strip()) for lvl, msg in WARNING_RE.findall(log)]
    dropped = set(ENUM_IGNORED_RE.findall(log))
    enum_vars = {v.name for i in infos.values() for v in i.md.modelVariables if v.type == "Enumeration"}
    assert dropped == enum_vars, (dropped, enum_vars)
    others = [p for p in problems if not ENUM_IGNORED_RE.search(p[1])]
    assert not others, f"libcosim complained: {others}"
    for comp, i in infos.items():
        assert set(run["variables"][comp]) == {v.name for v in i.md.modelVariables} - enum_vars

    # it ran 10 s in the 1 ms steps of the OSP annotation
    n = int(round(CL.STOP / CL.STEP))
    assert run["current_time"] == stop_ns
    assert np.array_equal(run["steps"], np.arange(1, n + 1))
    assert np.array_equal(run["t_ns"], np.arange(1, n + 1, dtype=np.int64) * 1_000_000)

    # bit for bit the libcosim scheme wired by hand with the default set
    by_hand = loop_runs(DEFAULT_SET, "libcosim")
    for comp, name in observe:
        got, want = run[(comp, name)], by_hand[name]
        assert np.array_equal(got, want), f"{comp}.{name}: max diff {np.abs(got - want).max():.3e}"

    # and close to fmpy's SSP run: both are the same one-step-delay Jacobi scheme and
    # differ only in how it starts (libcosim transfers the initial outputs, so F(x0)
    # acts on the first step; fmpy starts its connectors at 0, so F = 0 on two steps)
    r = fmpy_ssp_runs(DEFAULT_SET)
    d = {s: float(np.abs(run[("plant", s)] - r[f"plant.{s}"][:n]).max()) for s in STATE}
    record_property("libcosim_vs_fmpy", d)
    assert 0.0 < d["theta"] < CL.SETTLED_THETA, d
    late = run["t_ns"] >= int((CL.STOP - CL.LATE) * 1e9)
    assert np.abs(run[("plant", "theta")][late]).max() < CL.SETTLED_THETA
    assert np.abs(run[("plant", "x")][late]).max() < CL.SETTLED_X


@pytest.fixture(scope="module")
def variant_dir(closed_loop_ssp, tmp_path_factory):
    """The SSP extracted once; variant(name, ssd_text) makes a directory with that
    SystemStructure.ssd and the same resources (libcosim loads directories)."""
    base = tmp_path_factory.mktemp("ssp_extracted")
    with zipfile.ZipFile(closed_loop_ssp) as z:
        z.extractall(base)
    original = (base / "SystemStructure.ssd").read_text(encoding="utf-8")

    def variant(name, ssd_text):
        d = tmp_path_factory.mktemp(f"ssp_{name}")
        (d / "resources").symlink_to(base / "resources", target_is_directory=True)
        (d / "SystemStructure.ssd").write_text(ssd_text, encoding="utf-8")
        return d

    variant.original = original
    return variant


def component_bindings_for(original: str, ps) -> str:
    """The SSD with each component's inline binding replaced by the set ``ps``
    (bare names; Enumeration values as ssv:Integer, the only form libcosim parses)."""
    root = etree.fromstring(original.encode("utf-8"))
    for comp in root.findall("ssd:System/ssd:Elements/ssd:Component", SSP_NS):
        for old in comp.findall("ssd:ParameterBindings", SSP_NS):
            comp.remove(old)
        values = [(p.variable, p.type, ps.fmi_value(p)) for p in ps.parameters if p.component == comp.get("name")]
        pbs = etree.Element(f"{{{NS_SSD}}}ParameterBindings")
        pb = etree.SubElement(pbs, f"{{{NS_SSD}}}ParameterBinding")
        pv = etree.SubElement(pb, f"{{{NS_SSD}}}ParameterValues")
        pset = etree.SubElement(pv, f"{{{NS_SSV}}}ParameterSet", version="1.0", name=ps.name)
        params = etree.SubElement(pset, f"{{{NS_SSV}}}Parameters")
        for var, t, value in values:
            p = etree.SubElement(params, f"{{{NS_SSV}}}Parameter", name=var)
            tag = "Integer" if t == "Enumeration" else t
            etree.SubElement(p, f"{{{NS_SSV}}}{tag}", value=repr(value) if tag == "Real" else str(value))
        connectors = comp.find("ssd:Connectors", SSP_NS)
        connectors.addnext(pbs)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8").decode("utf-8")


def test_libcosim_can_select_only_smc_sets_without_friction(variant_dir, ssp_parameter_sets, infos, capfd,
                                                           loop_runs):
    """Each parameter set given to libcosim as component bindings: libcosim drops
    controller.algorithm and plant.friction_model (Enumeration), so a set is only
    what it says when those keep their start values -- the SMC sets without
    friction."""
    selectable = set()
    for name, ps in sorted(ssp_parameter_sets.items()):
        d = variant_dir(name, component_bindings_for(variant_dir.original, ps))
        capfd.readouterr()
        libcosim_run(d, [])
        log = capfd.readouterr().out
        dropped = {(c, v) for s, c, v in DROPPED_RE.findall(log) if s == name}
        for c, v in dropped:
            assert infos[c].var(v).type == "Enumeration", f"libcosim dropped {c}.{v} of {name}"
        changed = {(c, v) for c, v in dropped if ps.for_component(c)[v] != int(infos[c].start(v))}
        if not changed:
            selectable.add(name)
    expected = {n for n, ps in ssp_parameter_sets.items()
                if ps.get("controller", "algorithm").value == "SMC" and ps.get("plant", "friction_model") is None}
    assert selectable == expected, f"selectable under libcosim: {sorted(selectable)}, expected {sorted(expected)}"

    # nominal_AFSMC through libcosim runs SMC: its first second equals the SMC run
    d = variant_dir("nominal_AFSMC_run", component_bindings_for(variant_dir.original,
                                                                ssp_parameter_sets["nominal_AFSMC"]))
    run = libcosim_run(d, [("plant", "theta")], stop_ns=1_000_000_000)
    smc = loop_runs(DEFAULT_SET, "libcosim")
    afsmc = loop_runs("nominal_AFSMC", "libcosim")
    assert np.array_equal(run[("plant", "theta")], smc.theta[:1000])
    assert not np.array_equal(run[("plant", "theta")], afsmc.theta[:1000])


ABORT_PROBE = textwrap.dedent("""
    import sys
    from libcosimpy.CosimExecution import CosimExecution
    CosimExecution.from_ssp_file(sys.argv[1])
    print("loaded")
""")


@pytest.mark.parametrize("variant,message", [
    ("enum_connector", r"ssp_parser\.cpp:\d+: Internal error: Don't know how to handle Enumeration type!"),
    ("enum_value", r"ssp_parser\.cpp:\d+: Internal error"),
])
def test_libcosim_aborts_on_ssp_enumeration_types(variant_dir, variant, message):
    """Why the SSD has no Enumeration connector and the component bindings no
    ssv:Enumeration: libcosim aborts the process on either."""
    text = variant_dir.original
    if variant == "enum_connector":
        text, n = re.subn(r'(<ssd:Connector name="F_max")',
                          r'<ssd:Connector name="algorithm" kind="parameter"><ssc:Enumeration name="Algorithm"/>'
                          r'</ssd:Connector>\1', text)
    else:
        text, n = re.subn(r'(<ssv:Parameter name="x0">)',
                          r'<ssv:Parameter name="friction_model"><ssv:Enumeration value="paper"/></ssv:Parameter>\1',
                          text)
    assert n == 1
    d = variant_dir(variant, text)
    p = subprocess.run([sys.executable, "-c", ABORT_PROBE, str(d)], capture_output=True, text=True, timeout=60)
    assert p.returncode == -6 and "loaded" not in p.stdout, (p.returncode, p.stdout[-500:], p.stderr[-500:])
    assert re.search(message, p.stderr), p.stderr[-500:]
    # the unmodified SSD loads
    ok = subprocess.run([sys.executable, "-c", ABORT_PROBE, str(variant_dir("plain", variant_dir.original))],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "loaded" in ok.stdout, (ok.returncode, ok.stderr[-500:])

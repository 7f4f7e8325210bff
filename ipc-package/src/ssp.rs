//! `IPC_ClosedLoop.ssp`: the closed loop as an SSP 1.0 package, written by `ipc bundle`.
//!
//! # Contents
//!
//! ```text
//! SystemStructure.ssd            the system "IPC_ClosedLoop"
//! resources/IPC_Plant.fmu        component "plant"
//! resources/IPC_Controller.fmu   component "controller"
//! resources/<case>_<alg>.ssv     one parameter set per case x algorithm (e.g. nominal_SMC.ssv)
//! ```
//!
//! Everything is derived from the declarations the FMUs are built from and from the case table:
//! the connectors from the variable lists of `IPC_Plant` / `IPC_Controller` (`ModelInfo`), the
//! connections from `ipc_sim::cases::CONNECTIONS`, the parameter sets from `paper_cases()`,
//! `extra_cases()` and `ALGORITHMS`, the default experiment from the cases' stop time and step.
//! A parameter set holds only what the case changes against the FMUs' start values, with
//! hierarchical names (`plant.x0`, `controller.algorithm`), the SSP 1.0 naming for a binding on
//! the system. Enumeration parameters are `ssv:Integer` with the item's value, the item named in
//! the parameter's description (`enumeration Algorithm, item SMC`), because fmpy cannot apply
//! SSP's `ssv:Enumeration` (below); the enumeration types are declared in the SSD and in each .ssv.
//!
//! The SSD binds the default set, nominal SMC, twice with the same values:
//! * on the system: `<ssd:ParameterBinding source="resources/nominal_SMC.ssv"/>` (the SSP way);
//! * inline on each component, bare names, without the Enumeration parameters (their nominal SMC
//!   values are the FMUs' start values; `write_closed_loop` checks that). This copy is for
//!   libcosim, which reads only component bindings (see below). For a tool that applies both,
//!   the system binding takes precedence (SSP 1.0), and the values are identical anyway.
//!
//! Enumeration variables (`plant.friction_model`, `controller.algorithm`) have no connector: a
//! connector's type must be the FMU variable's type (ssc:Enumeration), which libcosim cannot
//! parse (it aborts the process), and SSP only requires connectors for connected variables.
//! They are parameterised by name through the bindings like every other parameter.
//!
//! # What the masters do with it (fmpy 0.3.32, libcosimpy 0.0.6; tests/python/test_ssp.py)
//!
//! **fmpy** (`fmpy.ssp.simulation.simulate_ssp`): validates the SSD and the bound .ssv against
//! the SSP 1.0 schemas and parses the ParameterBindings, but never applies them: the only
//! parameters it sets are those of its `parameter_set=` argument (hierarchical names, set after
//! fmi2SetupExperiment, before fmi2EnterInitializationMode). So every case, the default one too,
//! is selected with `parameter_set=fmpy.ssp.ssd.read_ssv(ssp, resource="resources/X.ssv")`
//! (the README snippet, run as written by tests/python/test_ssp.py). It passes every Integer or
//! Enumeration value through `int()`, which fails on an item name (`ValueError: invalid literal
//! for int() with base 10: 'SMC'`): hence the Integer values. It ignores the DefaultExperiment
//! (pass `stop_time=10.0, step_size=1e-3`). Its master is a Jacobi scheme with all connector
//! values starting at 0.0: each step it sets a component's inputs, steps it, reads its outputs,
//! and only after all components have stepped copies outputs to inputs; time is accumulated
//! (`time += step_size`, 10001 steps to 10 s). So the force on [t_k, t_k+1] is the controller's
//! output from the plant output at t_k-1 (one step of delay, F = 0 on the first two steps),
//! not the zero-delay loop of `ipc_sim::closed_loop`.
//!
//! **libcosim** (`CosimExecution.from_ssp_file`): loads the .ssp (or its directory), reads the
//! connections, the DefaultExperiment start time and the step size from the OSP annotation on
//! the DefaultExperiment, and applies the first ParameterBinding of each *component* as the
//! default parameter set; it ignores bindings on the system (so the .ssv files are never read
//! by it) and the C API cannot select another set by name. It cannot parse `ssc:Enumeration`
//! connectors nor `ssv:Enumeration` values: the process aborts (SIGABRT) with
//! "ssp_parser.cpp:42: Internal error: Don't know how to handle Enumeration type!" resp.
//! "ssp_parser.cpp:69: Internal error". It drops FMI Enumeration variables when it loads an FMU
//! ("FMI 2.0 Enumeration variable type not supported, variable with name friction_model will be
//! ignored"), and a binding that sets one only warns ("SSP parameter set X: Invalid system
//! structure: No such variable: plant:friction_model"). So neither `algorithm` nor
//! `friction_model` can be set through it: of the cases only the SMC ones without friction are
//! reachable (by editing the component bindings), and from this SSP as it is the default,
//! nominal SMC. Its fixed-step master is a Jacobi scheme too, with the outputs transferred once
//! at initialisation: the force on [t_k, t_k+1] is the controller's output from the plant output
//! at t_k-1, on the first step F(x0); time is integer nanoseconds.
//!
//! Both schemes are wired by hand in tests/python/conftest.py (`ClosedLoop`) and reproduce the
//! masters' runs bit for bit; against the zero-delay loop they differ by the one-step delay
//! (max |delta theta| 2.3e-3 rad for nominal SMC at 1 ms, halving with the step).
//!
//! `write_closed_loop` refuses FMUs whose GUID is not the one of the declarations used here (an
//! FMU from another build would not match the connectors). No signal dictionary (ssb) or
//! parameter mapping (ssm) is needed, so those namespaces are not declared.

use fmi_export::description::{escape, guid};
use fmi_export::variables::{Causality, EnumType, Kind, ModelInfo, Start, Unit, Variable};
use ipc_sim::cases::{extra_cases, paper_cases, Case, Component, Value, ALGORITHMS, CONNECTIONS};
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::{description, ssv, PackageError};

/// Why the closed-loop package could not be made: an FMU in the folder is missing or not built
/// from these declarations, or the declarations and the case table disagree.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    #[error("cannot read {}: {source}", path.display())]
    ReadFmu { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Description(#[from] description::FmuError),
    #[error("{} was not built from this source (its GUID is not {expected}): run `ipc bundle` again", path.display())]
    OtherBuild { path: PathBuf, expected: String },
    #[error("{model} has no variable '{name}' (component '{component}')")]
    NoVariable { model: &'static str, name: String, component: &'static str },
    #[error("{model} declares no enumeration type '{type_name}'")]
    NoEnumeration { model: &'static str, type_name: String },
    #[error("{component}.{name} is not a parameter or input, it cannot be parameterised")]
    NotParameter { component: &'static str, name: String },
    #[error("{component}.{name} is {kind:?}, the case gives {value:?}")]
    WrongType { component: &'static str, name: String, kind: Kind, value: Value },
    #[error("{component}.{name} = {value} is not an item of the enumeration {type_name}")]
    NotAnItem { component: &'static str, name: String, value: i32, type_name: &'static str },
    #[error("{what}: {value} is not a finite number")]
    NotFinite { what: String, value: f64 },
    #[error("{component}.{name} is set twice")]
    SetTwice { component: &'static str, name: String },
    #[error("parameter set {set}: {source}")]
    InSet { set: String, source: Box<SspError> },
    #[error("two parameter sets are named {0}")]
    DuplicateSet(String),
    #[error("no case '{case}' with algorithm {algorithm} for the default set")]
    NoDefaultSet { case: &'static str, algorithm: &'static str },
    #[error(
        "default parameter set {set}: {component}.{name} = {value:?} differs from its start value {start:?}; the \
         inline component bindings cannot carry Enumeration values (libcosim), so the default set must keep them at \
         their start values"
    )]
    DefaultEnumeration { set: String, component: &'static str, name: &'static str, value: Value, start: Option<i32> },
    #[error(
        "parameter set {set} runs {stop_time} s with step {step} s, the default set {default_stop_time} s with step \
         {default_step} s: an SSD has one DefaultExperiment"
    )]
    Experiment { set: String, stop_time: f64, step: f64, default_stop_time: f64, default_step: f64 },
    #[error("connection {from}.{output} -> {to}.{input}: needs an output and an input of the same type")]
    Connection { from: &'static str, output: &'static str, to: &'static str, input: &'static str },
    #[error("the FMUs declare different {what} named {name}")]
    Conflicting { what: &'static str, name: &'static str },
}

pub const SSP_FILE: &str = "IPC_ClosedLoop.ssp";
const SYSTEM_NAME: &str = "IPC_ClosedLoop";
const DEFAULT_SET: (&str, &str) = ("nominal", "SMC");

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub(crate) const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub(crate) const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// Open Simulation Platform annotations (libcosim reads the step size from them).
const NS_OSP: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";
const OSP_ANNOTATION: &str = "com.opensimulationplatform";

const COMPONENTS: [Component; 2] = [Component::Plant, Component::Controller];

fn info(c: Component) -> &'static ModelInfo {
    match c {
        Component::Plant => &ipc_plant_model::INFO,
        Component::Controller => &ipc_controller_model::INFO,
    }
}

fn fmu_file(c: Component) -> String {
    format!("{}.fmu", info(c).model_identifier)
}

/// Real value as a valid xs:double that reads back to the same bits.
fn real(v: f64, what: impl FnOnce() -> String) -> Result<String, SspError> {
    if v.is_finite() {
        Ok(format!("{v:?}"))
    } else {
        Err(SspError::NotFinite { what: what(), value: v })
    }
}

fn variable(c: Component, name: &str) -> Result<&'static Variable, SspError> {
    info(c).variables.iter().find(|v| v.name == name).ok_or_else(|| SspError::NoVariable {
        model: info(c).model_identifier,
        name: name.to_string(),
        component: c.instance_name(),
    })
}

fn enumeration(c: Component, type_name: &str) -> Result<&'static EnumType, SspError> {
    info(c)
        .enumerations
        .iter()
        .find(|e| e.name == type_name)
        .ok_or_else(|| SspError::NoEnumeration { model: info(c).model_identifier, type_name: type_name.to_string() })
}

/// One parameter of a set, checked against the FMU's declaration.
struct Param {
    component: Component,
    var: &'static Variable,
    value: Value,
}

impl Param {
    fn new(component: Component, name: &str, value: Value) -> Result<Param, SspError> {
        let var = variable(component, name)?;
        let instance = component.instance_name();
        if !matches!(var.causality, Causality::Parameter | Causality::Input) {
            return Err(SspError::NotParameter { component: instance, name: name.to_string() });
        }
        let ok = matches!(
            (var.kind, value),
            (Kind::Real, Value::Real(_))
                | (Kind::Integer, Value::Integer(_))
                | (Kind::Enumeration(_), Value::Integer(_))
        );
        if !ok {
            return Err(SspError::WrongType { component: instance, name: name.to_string(), kind: var.kind, value });
        }
        if let (Kind::Enumeration(t), Value::Integer(i)) = (var.kind, value) {
            let e = enumeration(component, t)?;
            if !e.items.iter().any(|item| item.value == i) {
                return Err(SspError::NotAnItem {
                    component: instance,
                    name: name.to_string(),
                    value: i,
                    type_name: t,
                });
            }
        }
        if let Value::Real(x) = value {
            real(x, || format!("{instance}.{name}"))?;
        }
        Ok(Param { component, var, value })
    }

    fn is_enumeration(&self) -> bool {
        matches!(self.var.kind, Kind::Enumeration(_))
    }

    /// The parameter under `name` (hierarchical or bare), typed by the FMU's declaration.
    fn ssv(&self, name: String) -> ssv::Parameter<'static> {
        let value = match (self.var.kind, self.value) {
            (Kind::Real, Value::Real(x)) => ssv::Value::Real { value: x, unit: self.var.unit },
            (Kind::Integer, Value::Integer(i)) => ssv::Value::Integer(i),
            (Kind::Enumeration(t), Value::Integer(i)) => {
                let e = enumeration(self.component, t).expect("checked in Param::new");
                let item = e.items.iter().find(|it| it.value == i).expect("checked in Param::new");
                ssv::Value::Enumeration { item: item.name, value: i, type_name: t }
            }
            _ => unreachable!("checked in Param::new"),
        };
        ssv::Parameter { name, value }
    }
}

/// A case with one of the algorithms: what one .ssv file holds.
struct ParamSet {
    name: String,
    description: String,
    params: Vec<Param>,
    stop_time: f64,
    step: f64,
}

impl ParamSet {
    fn new(case: &Case, algorithm: (&str, i32)) -> Result<ParamSet, SspError> {
        let name = format!("{}_{}", case.id, algorithm.0);
        let in_set = |e: SspError| SspError::InSet { set: name.clone(), source: Box::new(e) };
        let mut params =
            vec![Param::new(Component::Controller, "algorithm", Value::Integer(algorithm.1)).map_err(in_set)?];
        for (component, var, value) in &case.parameters {
            let p = Param::new(*component, var, *value).map_err(in_set)?;
            if params.iter().any(|q| q.component == p.component && q.var.name == p.var.name) {
                return Err(in_set(SspError::SetTwice { component: component.instance_name(), name: var.to_string() }));
            }
            params.push(p);
        }
        Ok(ParamSet {
            description: format!("{} -- controller {}", case.title, algorithm.0),
            name,
            params,
            stop_time: case.stop_time,
            step: case.step,
        })
    }

    fn file(&self) -> String {
        format!("resources/{}.ssv", self.name)
    }

    /// The .ssv file: hierarchical names, with the enumerations and units it uses.
    fn ssv(&self) -> String {
        let mut set = ssv::Set::new(&self.name, format!("ipc bundle {}", env!("CARGO_PKG_VERSION")));
        set.description = Some(self.description.clone());
        for p in &self.params {
            set.push(p.ssv(format!("{}.{}", p.component.instance_name(), p.var.name)), info(p.component));
        }
        set.render()
    }
}

pub(crate) fn write_enumeration(w: &mut String, e: &EnumType, indent: &str) {
    let _ =
        writeln!(w, r#"{indent}<ssc:Enumeration name="{}" description="{}">"#, escape(e.name), escape(e.description));
    for item in e.items {
        let _ = writeln!(w, r#"{indent}  <ssc:Item name="{}" value="{}"/>"#, escape(item.name), item.value);
    }
    let _ = writeln!(w, "{indent}</ssc:Enumeration>");
}

pub(crate) fn write_unit(w: &mut String, u: &Unit, indent: &str) {
    const BASE: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];
    let mut attrs = String::new();
    for (name, exp) in BASE.iter().zip(u.base) {
        if exp != 0 {
            let _ = write!(attrs, r#" {name}="{exp}""#);
        }
    }
    let _ = writeln!(w, r#"{indent}<ssc:Unit name="{}"><ssc:BaseUnit{attrs}/></ssc:Unit>"#, escape(u.name));
}

/// Connector kind of an FMI 2.0 causality (None: no connector).
fn connector_kind(c: Causality) -> Option<&'static str> {
    match c {
        Causality::Input => Some("input"),
        Causality::Output => Some("output"),
        Causality::Parameter => Some("parameter"),
        Causality::CalculatedParameter => Some("calculatedParameter"),
        Causality::Local => None,
    }
}

fn write_connectors(w: &mut String, c: Component) {
    w.push_str("        <ssd:Connectors>\n");
    for v in info(c).variables {
        let Some(kind) = connector_kind(v.causality) else { continue };
        let ty = match v.kind {
            Kind::Real => match v.unit {
                Some(u) => format!(r#"<ssc:Real unit="{}"/>"#, escape(u)),
                None => "<ssc:Real/>".to_string(),
            },
            Kind::Integer => "<ssc:Integer/>".to_string(),
            Kind::Boolean => "<ssc:Boolean/>".to_string(),
            Kind::String => "<ssc:String/>".to_string(),
            // No connector: see the module comment.
            Kind::Enumeration(_) => continue,
        };
        let _ = writeln!(
            w,
            r#"          <ssd:Connector name="{}" kind="{kind}" description="{}">{ty}</ssd:Connector>"#,
            escape(v.name),
            escape(v.description)
        );
    }
    w.push_str("        </ssd:Connectors>\n");
}

/// Enumeration values of the default set must be the start values: the inline component
/// bindings (read by libcosim) leave them out.
fn check_default_enumerations(default: &ParamSet) -> Result<(), SspError> {
    for p in default.params.iter().filter(|p| p.is_enumeration()) {
        let start = match p.var.start {
            Some(Start::Integer(i)) => Some(i),
            _ => None,
        };
        if start
            != Some(match p.value {
                Value::Integer(i) => i,
                Value::Real(_) => unreachable!("checked in Param::new"),
            })
        {
            return Err(SspError::DefaultEnumeration {
                set: default.name.clone(),
                component: p.component.instance_name(),
                name: p.var.name,
                value: p.value,
                start,
            });
        }
    }
    Ok(())
}

fn ssd(sets: &[ParamSet], default: &ParamSet) -> Result<String, SspError> {
    let mut w = String::new();
    w.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        w,
        r#"<ssd:SystemStructureDescription xmlns:ssd="{NS_SSD}" xmlns:ssc="{NS_SSC}" xmlns:ssv="{NS_SSV}" xmlns:osp="{NS_OSP}" version="1.0" name="{SYSTEM_NAME}" description="Inverted pendulum on a cart (IPC_Plant) under SMC / AFSMC (IPC_Controller), closed loop" generationTool="ipc bundle {}">"#,
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        w,
        r#"  <ssd:System name="{SYSTEM_NAME}" description="Plant sensor outputs to controller inputs, controller force to plant">"#
    );
    let _ = writeln!(w, "    <ssd:ParameterBindings>");
    let _ = writeln!(
        w,
        r#"      <ssd:ParameterBinding type="application/x-ssp-parameter-set" source="{}" description="Default parameter set; the other cases: {}"/>"#,
        escape(&default.file()),
        escape(&sets.iter().filter(|s| s.name != default.name).map(|s| s.file()).collect::<Vec<_>>().join(" "))
    );
    let _ = writeln!(w, "    </ssd:ParameterBindings>");
    w.push_str("    <ssd:Elements>\n");
    for c in COMPONENTS {
        let _ = writeln!(
            w,
            r#"      <ssd:Component name="{}" type="application/x-fmu-sharedlibrary" source="resources/{}" implementation="CoSimulation" description="{}">"#,
            c.instance_name(),
            escape(&fmu_file(c)),
            escape(info(c).description)
        );
        write_connectors(&mut w, c);
        let own: Vec<&Param> = default.params.iter().filter(|p| p.component == c && !p.is_enumeration()).collect();
        if !own.is_empty() {
            w.push_str("        <ssd:ParameterBindings>\n");
            w.push_str("          <ssd:ParameterBinding type=\"application/x-ssp-parameter-set\" description=\"The default set for masters that read only component bindings (same values as the system binding)\">\n");
            w.push_str("            <ssd:ParameterValues>\n");
            let _ = writeln!(w, r#"              <ssv:ParameterSet version="1.0" name="{}">"#, escape(&default.name));
            w.push_str("                <ssv:Parameters>\n");
            for p in own {
                ssv::write_parameter(&mut w, &p.ssv(p.var.name.to_string()), "                  ");
            }
            w.push_str("                </ssv:Parameters>\n");
            w.push_str("              </ssv:ParameterSet>\n");
            w.push_str("            </ssd:ParameterValues>\n");
            w.push_str("          </ssd:ParameterBinding>\n");
            w.push_str("        </ssd:ParameterBindings>\n");
        }
        w.push_str("      </ssd:Component>\n");
    }
    w.push_str("    </ssd:Elements>\n");
    w.push_str("    <ssd:Connections>\n");
    for (from, out, to, inp) in CONNECTIONS {
        let (vo, vi) = (variable(from, out)?, variable(to, inp)?);
        if vo.causality != Causality::Output || vi.causality != Causality::Input || vo.kind != vi.kind {
            return Err(SspError::Connection {
                from: from.instance_name(),
                output: out,
                to: to.instance_name(),
                input: inp,
            });
        }
        let _ = writeln!(
            w,
            r#"      <ssd:Connection startElement="{}" startConnector="{}" endElement="{}" endConnector="{}"/>"#,
            from.instance_name(),
            escape(out),
            to.instance_name(),
            escape(inp)
        );
    }
    w.push_str("    </ssd:Connections>\n");
    w.push_str("  </ssd:System>\n");

    // Enumeration types and units of both FMUs (same name must mean the same definition).
    let mut enums: Vec<&EnumType> = Vec::new();
    let mut units: Vec<&Unit> = Vec::new();
    for c in COMPONENTS {
        for e in info(c).enumerations {
            match enums.iter().find(|x| x.name == e.name) {
                None => enums.push(e),
                Some(x) if x.items.iter().map(|i| (i.name, i.value)).eq(e.items.iter().map(|i| (i.name, i.value))) => {}
                Some(_) => return Err(SspError::Conflicting { what: "enumerations", name: e.name }),
            }
        }
        for u in info(c).units {
            match units.iter().find(|x| x.name == u.name) {
                None => units.push(u),
                Some(x) if x.base == u.base => {}
                Some(_) => return Err(SspError::Conflicting { what: "units", name: u.name }),
            }
        }
    }
    w.push_str("  <ssd:Enumerations>\n");
    for e in enums {
        write_enumeration(&mut w, e, "    ");
    }
    w.push_str("  </ssd:Enumerations>\n");
    w.push_str("  <ssd:Units>\n");
    for u in units {
        write_unit(&mut w, u, "    ");
    }
    w.push_str("  </ssd:Units>\n");
    let _ = writeln!(
        w,
        r#"  <ssd:DefaultExperiment startTime="0.0" stopTime="{}">"#,
        real(default.stop_time, || "the default stop time".into())?
    );
    w.push_str("    <ssd:Annotations>\n");
    let _ = writeln!(w, r#"      <ssc:Annotation type="{OSP_ANNOTATION}">"#);
    let _ = writeln!(
        w,
        r#"        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{}"/></osp:Algorithm>"#,
        real(default.step, || "the default step".into())?
    );
    w.push_str("      </ssc:Annotation>\n");
    w.push_str("    </ssd:Annotations>\n");
    w.push_str("  </ssd:DefaultExperiment>\n");
    w.push_str("</ssd:SystemStructureDescription>\n");
    Ok(w)
}

/// The FMU archive in `fmu_dir` for `c`, checked to be built from the declarations used here.
fn read_fmu(fmu_dir: &Path, c: Component) -> Result<Vec<u8>, SspError> {
    let path = fmu_dir.join(fmu_file(c));
    let bytes = std::fs::read(&path).map_err(|source| SspError::ReadFmu { path: path.clone(), source })?;
    let model = description::read_fmu(&path)?;
    let expected = guid(info(c));
    if model.guid != expected {
        return Err(SspError::OtherBuild { path, expected });
    }
    Ok(bytes)
}

/// All parameter sets: every case of `paper_cases()` and `extra_cases()` with every algorithm.
fn parameter_sets() -> Result<Vec<ParamSet>, SspError> {
    let mut sets = Vec::new();
    for case in paper_cases().iter().chain(extra_cases().iter()) {
        for alg in ALGORITHMS {
            let set = ParamSet::new(case, alg)?;
            if sets.iter().any(|s: &ParamSet| s.name == set.name) {
                return Err(SspError::DuplicateSet(set.name));
            }
            sets.push(set);
        }
    }
    Ok(sets)
}

/// Write `out_dir/IPC_ClosedLoop.ssp` with the FMUs from `fmu_dir`, through a temporary file so
/// that a failure leaves no half-written archive.
pub fn write_closed_loop(fmu_dir: &Path, out_dir: &Path) -> Result<PathBuf, PackageError> {
    let (sets, ssd, fmus) = checked_contents(fmu_dir)?;
    let path = out_dir.join(SSP_FILE);
    crate::write_archive(&path, |zip| {
        let deflated = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        // The FMUs are compressed archives already.
        let stored = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
        zip.start_file("SystemStructure.ssd", deflated)?;
        zip.write_all(ssd.as_bytes())?;
        zip.add_directory("resources/", deflated)?;
        for (c, bytes) in &fmus {
            zip.start_file(format!("resources/{}", fmu_file(*c)), stored)?;
            zip.write_all(bytes)?;
        }
        for s in &sets {
            zip.start_file(s.file(), deflated)?;
            zip.write_all(s.ssv().as_bytes())?;
        }
        Ok(())
    })?;
    Ok(path)
}

/// What the package holds, checked: the parameter sets, the SSD and the two FMU archives.
#[allow(clippy::type_complexity)]
fn checked_contents(fmu_dir: &Path) -> Result<(Vec<ParamSet>, String, Vec<(Component, Vec<u8>)>), SspError> {
    let sets = parameter_sets()?;
    let default = sets
        .iter()
        .find(|s| s.name == format!("{}_{}", DEFAULT_SET.0, DEFAULT_SET.1))
        .ok_or(SspError::NoDefaultSet { case: DEFAULT_SET.0, algorithm: DEFAULT_SET.1 })?;
    check_default_enumerations(default)?;
    if let Some(s) = sets.iter().find(|s| s.stop_time != default.stop_time || s.step != default.step) {
        return Err(SspError::Experiment {
            set: s.name.clone(),
            stop_time: s.stop_time,
            step: s.step,
            default_stop_time: default.stop_time,
            default_step: default.step,
        });
    }
    let ssd = ssd(&sets, default)?;
    let fmus = COMPONENTS.map(|c| read_fmu(fmu_dir, c).map(|b| (c, b)));
    let fmus = fmus.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok((sets, ssd, fmus))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_parameter_set_per_case_and_algorithm() {
        let sets = parameter_sets().unwrap();
        let cases = paper_cases().len() + extra_cases().len();
        assert_eq!(sets.len(), cases * ALGORITHMS.len());
        let default = sets.iter().find(|s| s.name == "nominal_SMC").expect("default set");
        check_default_enumerations(default).unwrap();
        for s in &sets {
            let alg = s.params.iter().find(|p| p.var.name == "algorithm").expect("algorithm is set");
            assert!(s.name.ends_with(match alg.value {
                Value::Integer(1) => "_SMC",
                Value::Integer(2) => "_AFSMC",
                v => panic!("{}: algorithm {v:?}", s.name),
            }));
            let ssv = s.ssv();
            assert!(ssv.contains(&format!(r#"name="{}""#, s.name)), "{ssv}");
            let (item, value) = ALGORITHMS.iter().find(|(n, _)| s.name.ends_with(&format!("_{n}"))).unwrap();
            let expected = format!(
                r#"<ssv:Parameter name="controller.algorithm" description="enumeration Algorithm, item {item}"><ssv:Integer value="{value}"/>"#
            );
            assert!(ssv.contains(&expected), "{ssv}");
        }
    }

    #[test]
    fn ssd_binds_the_default_set_and_has_no_enumeration_connector() {
        let sets = parameter_sets().unwrap();
        let default = sets.iter().find(|s| s.name == "nominal_SMC").unwrap();
        let text = ssd(&sets, default).unwrap();
        assert!(text.contains(r#"source="resources/nominal_SMC.ssv""#));
        assert!(!text.contains("<ssc:Enumeration name=\"Algorithm\"/>") && !text.contains("<ssv:Enumeration"));
        for (from, out, to, inp) in CONNECTIONS {
            let c = format!(
                r#"startElement="{}" startConnector="{out}" endElement="{}" endConnector="{inp}""#,
                from.instance_name(),
                to.instance_name()
            );
            assert!(text.contains(&c), "missing connection {c}");
        }
    }

    #[test]
    fn missing_fmu_is_an_error_and_leaves_nothing() {
        let dir = std::env::temp_dir().join(format!("ipc-ssp-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = write_closed_loop(&dir, &dir).unwrap_err();
        assert!(matches!(err, PackageError::ClosedLoop(SspError::ReadFmu { .. })), "{err:?}");
        let err = err.to_string();
        assert!(err.contains("cannot read") && err.contains("IPC_Plant.fmu"), "{err}");
        assert!(!dir.join(SSP_FILE).exists() && !dir.join(format!(".{SSP_FILE}.partial")).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_fmu_of_another_build_is_refused_by_the_guid_its_description_declares() {
        let dir = std::env::temp_dir().join(format!("ipc-ssp-guid-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let info = &ipc_plant_model::INFO;
        let ours = guid(info);
        let xml = fmi_export::description::model_description(info).replace(&ours, "{another-build}");
        let mut zip = zip::ZipWriter::new(std::fs::File::create(dir.join("IPC_Plant.fmu")).unwrap());
        zip.start_file("modelDescription.xml", zip::write::SimpleFileOptions::default()).unwrap();
        zip.write_all(xml.as_bytes()).unwrap();
        zip.finish().unwrap();
        match write_closed_loop(&dir, &dir) {
            Err(PackageError::ClosedLoop(SspError::OtherBuild { expected, .. })) => assert_eq!(expected, ours),
            other => panic!("{other:?}"),
        }
        assert!(!dir.join(SSP_FILE).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

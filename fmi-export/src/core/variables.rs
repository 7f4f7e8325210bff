//! Variable declarations: the one place an FMU says what it exposes.
//!
//! An FMU crate lists its variables once with [`declare_variables!`](crate::declare_variables);
//! the value references, the get/set dispatch of the C ABI and `modelDescription.xml` are all
//! derived from that list.

/// Causality (the same five values and names in FMI 2.0 and 3.0; FMI 3.0's `independent`
/// is the front-end's own `time` variable, not a declaration).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
}

impl Causality {
    /// The attribute value in the model description (both versions).
    pub fn name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

/// Variability (same values and names in FMI 2.0 and 3.0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    /// The attribute value in the model description (both versions).
    pub fn name(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// The `initial` attribute (same values and names in FMI 2.0 and 3.0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Initial {
    /// The attribute value in the model description (both versions).
    pub fn name(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// Base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
    /// Enumeration with the name of its type (declared in [`ModelInfo::enumerations`]).
    Enumeration(&'static str),
}

impl Kind {
    /// The FMI 2.0 C type through which the variable is accessed.
    pub fn access_type(self) -> &'static str {
        match self {
            Kind::Real => "Real",
            Kind::Integer | Kind::Enumeration(_) => "Integer",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
        }
    }

    /// The FMI 3.0 C type through which the variable is accessed: an Integer is an Int32,
    /// an enumeration is read and set as Int64 (FMI 3.0 section 2.2.7).
    pub fn fmi3_access_type(self) -> &'static str {
        match self {
            Kind::Real => "Float64",
            Kind::Integer => "Int32",
            Kind::Enumeration(_) => "Int64",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
        }
    }

    /// The element name of the variable in an FMI 3.0 description.
    pub fn fmi3_element(self) -> &'static str {
        match self {
            Kind::Real => "Float64",
            Kind::Integer => "Int32",
            Kind::Enumeration(_) => "Enumeration",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
        }
    }
}

/// Start value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(&'static str),
}

/// One model variable.
#[derive(Clone, Copy, Debug)]
pub struct Variable {
    pub name: &'static str,
    pub vr: u32,
    pub kind: Kind,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub description: &'static str,
    pub unit: Option<&'static str>,
    pub display_unit: Option<&'static str>,
    pub start: Option<Start>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// For outputs: the inputs they depend on directly (names); empty = on no input.
    pub depends_on: &'static [&'static str],
    /// Model Exchange: this variable is the time derivative of the named continuous state
    /// (`derivative` attribute). The states are ordered as their derivatives are declared.
    pub derivative_of: Option<&'static str>,
}

impl Variable {
    /// Defaults for the fields a declaration leaves out.
    pub const DEFAULT: Variable = Variable {
        name: "",
        vr: 0,
        kind: Kind::Real,
        causality: Causality::Local,
        variability: Variability::Continuous,
        initial: None,
        description: "",
        unit: None,
        display_unit: None,
        start: None,
        min: None,
        max: None,
        depends_on: &[],
        derivative_of: None,
    };

    /// May this variable be set in the given phase (FMI 2.0 section 4.2.4, CS state machine)?
    pub fn settable_in(&self, phase: crate::instance::Phase) -> bool {
        use crate::instance::Phase;
        let has_start = self.start.is_some();
        match phase {
            Phase::Instantiated => has_start && self.variability != Variability::Constant,
            Phase::InitializationMode => {
                self.causality == Causality::Input
                    || (has_start
                        && self.variability != Variability::Constant
                        && matches!(self.initial, None | Some(Initial::Exact)))
            }
            Phase::StepComplete | Phase::EventMode => {
                self.causality == Causality::Input
                    || (self.causality == Causality::Parameter && self.variability == Variability::Tunable)
            }
            // Between events only continuous inputs change (FMI 2.0 section 3.2.3): a
            // discrete input or a tunable parameter would change the equations without an event.
            Phase::ContinuousTimeMode => {
                self.causality == Causality::Input && self.variability == Variability::Continuous
            }
            _ => false,
        }
    }
}

/// Item of an enumeration type.
#[derive(Clone, Copy, Debug)]
pub struct EnumItem {
    pub name: &'static str,
    pub value: i32,
    pub description: &'static str,
}

/// Enumeration type.
#[derive(Clone, Copy, Debug)]
pub struct EnumType {
    pub name: &'static str,
    pub description: &'static str,
    pub items: &'static [EnumItem],
}

/// SI unit, as exponents of the base units, with optional display units.
#[derive(Clone, Copy, Debug)]
pub struct Unit {
    pub name: &'static str,
    /// Exponents of kg, m, s, A, K, mol, cd, rad.
    pub base: [i32; 8],
    /// `(name, factor)`: value in display unit = factor * value in this unit.
    pub display: &'static [(&'static str, f64)],
}

/// Log category declared in the model description.
#[derive(Clone, Copy, Debug)]
pub struct LogCategory {
    pub name: &'static str,
    pub description: &'static str,
}

/// The log categories every FMU of this family declares, in this order.
pub const LOG_CATEGORIES: &[LogCategory] = &[
    LogCategory {
        name: "logEvents",
        description: "Mode changes and discrete events inside the model, sent with message status fmi2OK (stick-slip, \
                      saturation, the angle guard); a hardware fault answered by the safe state and a re-arm are sent \
                      with message status fmi2Warning, even with logging off; the call itself returns fmi2OK",
    },
    LogCategory { name: "logStatusWarning", description: "Calls that returned fmi2Warning" },
    LogCategory { name: "logStatusDiscard", description: "Calls that returned fmi2Discard" },
    LogCategory { name: "logStatusError", description: "Calls that returned fmi2Error (on by default)" },
    LogCategory { name: "logStatusFatal", description: "Calls that returned fmi2Fatal (on by default)" },
    LogCategory { name: "logAll", description: "Everything, including each FMI call" },
];

/// Default experiment.
#[derive(Clone, Copy, Debug)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub tolerance: f64,
    pub step_size: f64,
}

/// Everything `modelDescription.xml` says about an FMU apart from its GUID.
#[derive(Debug)]
pub struct ModelInfo {
    pub model_name: &'static str,
    pub model_identifier: &'static str,
    pub description: &'static str,
    pub author: &'static str,
    pub version: &'static str,
    pub copyright: &'static str,
    pub license: &'static str,
    pub variables: &'static [Variable],
    pub enumerations: &'static [EnumType],
    pub units: &'static [Unit],
    pub default_experiment: DefaultExperiment,
    /// Model Exchange beside Co-Simulation, if the model provides it.
    pub model_exchange: Option<ModelExchange>,
    /// Whether the FMU uses its `resources/` folder.
    pub needs_resources: bool,
    /// Filled on first use by [`crate::description::guid`]; declare as `OnceLock::new()`.
    pub guid_cache: std::sync::OnceLock<String>,
}

/// What the model description declares of the Model Exchange interface beyond the variables.
#[derive(Clone, Copy, Debug)]
pub struct ModelExchange {
    /// `numberOfEventIndicators`.
    pub event_indicators: usize,
}

impl ModelInfo {
    /// The continuous states (value references), in the order of the state vector: the
    /// variables the `derivative_of` declarations name, in their order.
    pub fn continuous_states(&self) -> Vec<u32> {
        self.derivatives()
            .iter()
            .map(|d| {
                let der = &self.variables[*d as usize];
                let state = der.derivative_of.expect("derivatives() lists only derivatives");
                self.by_name(state)
                    .unwrap_or_else(|| panic!("{} is the derivative of {state}, which is not declared", der.name))
                    .vr
            })
            .collect()
    }
    /// The state derivatives (value references), in the order of the state vector.
    pub fn derivatives(&self) -> Vec<u32> {
        self.variables.iter().filter(|v| v.derivative_of.is_some()).map(|v| v.vr).collect()
    }

    /// Variable by value reference (value references are the declaration indices).
    #[inline]
    pub fn variable(&self, vr: u32) -> Option<&'static Variable> {
        self.variables.get(vr as usize)
    }
    /// Variable by name.
    pub fn by_name(&self, name: &str) -> Option<&'static Variable> {
        self.variables.iter().find(|v| v.name == name)
    }
    /// The item of enumeration type `type_name` with value `value` (`None`: no such type or item).
    pub fn enum_item(&self, type_name: &str, value: i32) -> Option<&'static EnumItem> {
        self.enumerations.iter().find(|e| e.name == type_name)?.items.iter().find(|i| i.value == value)
    }
    /// Value of an enumeration item by type and item name, for model code.
    pub fn enum_value(&self, type_name: &str, item: &str) -> Option<i32> {
        self.enumerations.iter().find(|e| e.name == type_name)?.items.iter().find(|i| i.name == item).map(|i| i.value)
    }
}

/// Declare the model variables once. Generates a module `vr` with one value-reference constant
/// per variable (named as the variable) and `pub static VARIABLES: &[Variable]`.
///
/// ```ignore
/// declare_variables! {
///     F: Real { causality: Input, variability: Continuous, unit: Some("N"), start: Some(Start::Real(0.0)),
///               description: "Force on the cart" },
/// }
/// ```
#[macro_export]
macro_rules! declare_variables {
    ( $( $name:ident : $kind:ident $( ($enum_type:literal) )? { $( $field:ident : $value:expr ),* $(,)? } ),* $(,)? ) => {
        #[allow(non_camel_case_types, dead_code, clippy::upper_case_acronyms)]
        #[repr(u32)]
        #[derive(Clone, Copy)]
        enum VariableIndex { $( $name ),* }

        /// Value references of the variables, one constant per variable, as named in the model
        /// description: the numbers a master passes to the C functions.
        #[allow(non_upper_case_globals, dead_code)]
        pub mod vr {
            $( pub const $name: u32 = super::VariableIndex::$name as u32; )*
        }

        /// Typed handles of the variables for the model code (`Values::real(var::x)`): reading a
        /// variable as another type than declared does not compile.
        #[allow(non_upper_case_globals, dead_code)]
        pub mod var {
            $( pub const $name: $crate::values::Var<$crate::declare_variables!(@type $kind)> =
                $crate::values::Var::new(super::VariableIndex::$name as u32); )*
        }

        /// The variable declarations, indexed by value reference.
        pub static VARIABLES: &[$crate::variables::Variable] = &[
            $( $crate::variables::Variable {
                name: stringify!($name),
                vr: VariableIndex::$name as u32,
                kind: $crate::declare_variables!(@kind $kind $( ($enum_type) )?),
                $( $field: $value, )*
                ..$crate::variables::Variable::DEFAULT
            } ),*
        ];
    };
    (@kind Enumeration ($t:literal)) => { $crate::variables::Kind::Enumeration($t) };
    (@kind $k:ident) => { $crate::variables::Kind::$k };
    (@type Enumeration) => { $crate::values::types::Integer };
    (@type $k:ident) => { $crate::values::types::$k };
}

/// SI units used by this family of FMUs, with the display units engineers expect.
pub mod units {
    use super::Unit;

    const fn unit(name: &'static str, base: [i32; 8], display: &'static [(&'static str, f64)]) -> Unit {
        Unit { name, base, display }
    }
    /// Degrees per radian, the factor of the `deg` display unit.
    pub const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

    //                                    kg m  s  A  K mol cd rad
    pub const ONE: Unit = unit("1", [0, 0, 0, 0, 0, 0, 0, 0], &[]);
    pub const S: Unit = unit("s", [0, 0, 1, 0, 0, 0, 0, 0], &[]);
    pub const M: Unit = unit("m", [0, 1, 0, 0, 0, 0, 0, 0], &[]);
    pub const M_PER_S: Unit = unit("m/s", [0, 1, -1, 0, 0, 0, 0, 0], &[]);
    pub const M_PER_S2: Unit = unit("m/s2", [0, 1, -2, 0, 0, 0, 0, 0], &[]);
    pub const RAD: Unit = unit("rad", [0, 0, 0, 0, 0, 0, 0, 1], &[("deg", DEG_PER_RAD)]);
    pub const RAD_PER_S: Unit = unit("rad/s", [0, 0, -1, 0, 0, 0, 0, 1], &[("deg/s", DEG_PER_RAD)]);
    pub const RAD_PER_M: Unit = unit("rad/m", [0, -1, 0, 0, 0, 0, 0, 1], &[]);
    pub const KG: Unit = unit("kg", [1, 0, 0, 0, 0, 0, 0, 0], &[]);
    pub const N: Unit = unit("N", [1, 1, -2, 0, 0, 0, 0, 0], &[]);
    pub const N_M: Unit = unit("N.m", [1, 2, -2, 0, 0, 0, 0, 0], &[]);
    pub const N_S_PER_M: Unit = unit("N.s/m", [1, 0, -1, 0, 0, 0, 0, 0], &[]);
    pub const N_M_S_PER_RAD: Unit = unit("N.m.s/rad", [1, 2, -1, 0, 0, 0, 0, -1], &[]);
    pub const A: Unit = unit("A", [0, 0, 0, 1, 0, 0, 0, 0], &[]);
    pub const HZ: Unit = unit("Hz", [0, 0, -1, 0, 0, 0, 0, 0], &[]);
    pub const N_M_PER_A: Unit = unit("N.m/A", [1, 2, -2, -1, 0, 0, 0, 0], &[]);
    /// A rate (a pole of a sliding surface), not a frequency.
    pub const PER_S: Unit = unit("1/s", [0, 0, -1, 0, 0, 0, 0, 0], &[]);
    pub const M_PER_S3: Unit = unit("m/s3", [0, 1, -3, 0, 0, 0, 0, 0], &[]);
    pub const M2_PER_S6: Unit = unit("m2/s6", [0, 2, -6, 0, 0, 0, 0, 0], &[]);
}

//! The defined dynamic symbols of an ELF64 little-endian shared library (what `nm -D
//! --defined-only` lists), read directly so that the test needs no binutils. Shared by the FMU
//! crates' export tests (`#[path]`-included).

#![allow(dead_code)] // each test uses its own part

use std::path::Path;

fn u16_at(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes(b[o..o + 2].try_into().unwrap())
}
fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}
fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().unwrap())
}

/// Names of the global or weak symbols defined in the library's `.dynsym`.
pub fn defined_dynamic_symbols(path: &Path) -> Vec<String> {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..4], b"\x7fELF", "{} is not an ELF file", path.display());
    assert_eq!((b[4], b[5]), (2, 1), "only ELF64 little endian is read");
    let (shoff, shentsize, shnum) = (u64_at(&b, 0x28) as usize, u16_at(&b, 0x3a) as usize, u16_at(&b, 0x3c) as usize);
    let section = |i: usize| {
        let o = shoff + i * shentsize;
        // (type, offset, size, link, entsize)
        (
            u32_at(&b, o + 4),
            u64_at(&b, o + 0x18) as usize,
            u64_at(&b, o + 0x20) as usize,
            u32_at(&b, o + 0x28) as usize,
            u64_at(&b, o + 0x38) as usize,
        )
    };
    const SHT_DYNSYM: u32 = 11;
    let dynsym = (0..shnum).map(section).find(|s| s.0 == SHT_DYNSYM).expect("no .dynsym section");
    let (_, off, size, link, entsize) = dynsym;
    let (_, str_off, _, _, _) = section(link);
    let mut names = Vec::new();
    for k in 1..size / entsize {
        let o = off + k * entsize;
        let (name, info, shndx) = (u32_at(&b, o) as usize, b[o + 4], u16_at(&b, o + 6));
        let binding = info >> 4; // 1 global, 2 weak
        if shndx == 0 || !(binding == 1 || binding == 2) {
            continue; // undefined (imported) or local
        }
        let start = str_off + name;
        let end = start + b[start..].iter().position(|c| *c == 0).unwrap();
        names.push(String::from_utf8_lossy(&b[start..end]).into_owned());
    }
    names.sort();
    names
}

/// The FMI 2.0 co-simulation functions (and the common ones) every FMU of this family exports.
pub const FMI2_CS_FUNCTIONS: &[&str] = &[
    "fmi2CancelStep",
    "fmi2DeSerializeFMUstate",
    "fmi2DoStep",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2FreeFMUstate",
    "fmi2FreeInstance",
    "fmi2GetBoolean",
    "fmi2GetBooleanStatus",
    "fmi2GetDirectionalDerivative",
    "fmi2GetFMUstate",
    "fmi2GetInteger",
    "fmi2GetIntegerStatus",
    "fmi2GetReal",
    "fmi2GetRealOutputDerivatives",
    "fmi2GetRealStatus",
    "fmi2GetStatus",
    "fmi2GetString",
    "fmi2GetStringStatus",
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2Instantiate",
    "fmi2Reset",
    "fmi2SerializeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SetBoolean",
    "fmi2SetDebugLogging",
    "fmi2SetFMUstate",
    "fmi2SetInteger",
    "fmi2SetReal",
    "fmi2SetRealInputDerivatives",
    "fmi2SetString",
    "fmi2SetupExperiment",
    "fmi2Terminate",
];

/// The FMI 2.0 Model Exchange functions, which the same libraries export beside the CS ones.
pub const FMI2_ME_FUNCTIONS: &[&str] = &[
    "fmi2CompletedIntegratorStep",
    "fmi2EnterContinuousTimeMode",
    "fmi2EnterEventMode",
    "fmi2GetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetNominalsOfContinuousStates",
    "fmi2NewDiscreteStates",
    "fmi2SetContinuousStates",
    "fmi2SetTime",
];

/// Every FMI 2.0 function (CS, ME and the common ones), sorted as the symbol list is.
pub fn fmi2_functions() -> Vec<String> {
    let mut all: Vec<String> = FMI2_CS_FUNCTIONS.iter().chain(FMI2_ME_FUNCTIONS).map(|s| s.to_string()).collect();
    all.sort();
    all
}

/// Every function of the FMI 3.0 headers (`fmi3Functions.h`), sorted: what the FMI 3.0
/// libraries export, those of capabilities they lack included (they refuse with a logged error).
pub const FMI3_FUNCTIONS: &[&str] = &[
    "fmi3ActivateModelPartition",
    "fmi3CompletedIntegratorStep",
    "fmi3DeserializeFMUState",
    "fmi3DoStep",
    "fmi3EnterConfigurationMode",
    "fmi3EnterContinuousTimeMode",
    "fmi3EnterEventMode",
    "fmi3EnterInitializationMode",
    "fmi3EnterStepMode",
    "fmi3EvaluateDiscreteStates",
    "fmi3ExitConfigurationMode",
    "fmi3ExitInitializationMode",
    "fmi3FreeFMUState",
    "fmi3FreeInstance",
    "fmi3GetAdjointDerivative",
    "fmi3GetBinary",
    "fmi3GetBoolean",
    "fmi3GetClock",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetContinuousStates",
    "fmi3GetDirectionalDerivative",
    "fmi3GetEventIndicators",
    "fmi3GetFMUState",
    "fmi3GetFloat32",
    "fmi3GetFloat64",
    "fmi3GetInt16",
    "fmi3GetInt32",
    "fmi3GetInt64",
    "fmi3GetInt8",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetOutputDerivatives",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3GetString",
    "fmi3GetUInt16",
    "fmi3GetUInt32",
    "fmi3GetUInt64",
    "fmi3GetUInt8",
    "fmi3GetVariableDependencies",
    "fmi3GetVersion",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateScheduledExecution",
    "fmi3Reset",
    "fmi3SerializeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SetBinary",
    "fmi3SetBoolean",
    "fmi3SetClock",
    "fmi3SetContinuousStates",
    "fmi3SetDebugLogging",
    "fmi3SetFMUState",
    "fmi3SetFloat32",
    "fmi3SetFloat64",
    "fmi3SetInt16",
    "fmi3SetInt32",
    "fmi3SetInt64",
    "fmi3SetInt8",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3SetString",
    "fmi3SetTime",
    "fmi3SetUInt16",
    "fmi3SetUInt32",
    "fmi3SetUInt64",
    "fmi3SetUInt8",
    "fmi3Terminate",
    "fmi3UpdateDiscreteStates",
];

/// The shared library `lib{name}.so` that `cargo test` built with the rlib the test links (in
/// the test executable's own `deps/` folder), else the one `cargo build` put one folder up.
pub fn cdylib(name: &str) -> std::path::PathBuf {
    // `cargo test` builds the crate's cdylib next to the test binary (target/<profile>/deps/)
    // and does not copy it up to target/<profile>/ as `cargo build` does; the copy up there may
    // be from an older build, so the one next to the test comes first.
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    let file = format!("lib{name}.so");
    [deps.join(&file), deps.parent().unwrap().join(&file)]
        .into_iter()
        .find(|p| p.exists())
        .unwrap_or_else(|| panic!("{file} not found next to {} (build the FMU crate's library)", exe.display()))
}

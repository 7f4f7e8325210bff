//! Only the FMI 3.0 functions leave the FMI 3.0 library: no fmi2* function (those are the FMI
//! 2.0 library's), no helper of any crate. Lists the defined dynamic symbols of the built library.

#[path = "../../../../fmi-export/tests/support/elf_symbols.rs"]
#[allow(dead_code)]
mod elf_symbols;

#[test]
fn only_the_fmi3_functions_are_exported() {
    let lib = elf_symbols::cdylib("ipc_controller_fmi3");
    let symbols = elf_symbols::defined_dynamic_symbols(&lib);
    let expected: Vec<String> = elf_symbols::FMI3_FUNCTIONS.iter().map(|s| s.to_string()).collect();
    assert_eq!(symbols, expected, "dynamic symbols of {}", lib.display());
}

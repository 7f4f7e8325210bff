//! Only the FMI functions (CS and ME) leave the library (issue 13: `callback_log` of fmi-sys was exported
//! too). Lists the defined dynamic symbols of the built shared library.

#[path = "../../../../fmi-export/tests/support/elf_symbols.rs"]
mod elf_symbols;

#[test]
fn only_the_fmi2_functions_are_exported() {
    let lib = elf_symbols::cdylib("ipc_plant");
    let symbols = elf_symbols::defined_dynamic_symbols(&lib);
    let expected = elf_symbols::fmi2_functions();
    assert_eq!(symbols, expected, "dynamic symbols of {}", lib.display());
}

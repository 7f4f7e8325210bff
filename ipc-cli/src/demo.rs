//! `ipc demo`: the paper's simulation study through the FMUs, written to target/report/.

pub fn run(_args: &[String]) -> Result<(), String> {
    Err("ipc demo is being written".into())
}

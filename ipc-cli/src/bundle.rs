//! `ipc bundle`: build the FMU libraries in release mode and pack standard FMU archives.

use fmi2_export::description::model_description;
use fmi2_export::documentation::documentation_html;
use fmi2_export::variables::ModelInfo;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One FMU of the project: its crate and what goes into its archive.
pub struct FmuSpec {
    pub package: &'static str,
    /// Library name of the crate (cargo writes lib<name>.so).
    pub library: &'static str,
    pub info: &'static ModelInfo,
    pub documentation: &'static str,
}

pub const FMUS: &[FmuSpec] = &[
    FmuSpec {
        package: "fmu-plant",
        library: "ipc_plant",
        info: &ipc_plant::INFO,
        documentation: ipc_plant::DOCUMENTATION,
    },
    FmuSpec {
        package: "fmu-controller",
        library: "ipc_controller",
        info: &ipc_controller::INFO,
        documentation: ipc_controller::DOCUMENTATION,
    },
];

/// Workspace root: the parent of this crate's manifest directory.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("crate lies inside the workspace").to_path_buf()
}

pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| workspace_root().join("target"))
}

fn platform_folder() -> Result<&'static str, String> {
    match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") => Ok("linux64"),
        ("linux", "x86") => Ok("linux32"),
        ("windows", "x86_64") => Ok("win64"),
        ("macos", _) => Ok("darwin64"),
        (os, arch) => Err(format!("no FMI 2.0 platform folder for {os}/{arch}")),
    }
}

/// File cargo writes for a cdylib named `library`.
fn cargo_library_file(library: &str) -> String {
    format!("{}{library}{}", std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX)
}

/// File name the standard requires inside the FMU: the model identifier, no prefix.
fn fmu_library_file(identifier: &str) -> String {
    format!("{identifier}{}", std::env::consts::DLL_SUFFIX)
}

/// Build all FMU libraries with cargo (release profile).
fn build_libraries() -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(workspace_root()).args(["build", "--release", "--lib"]);
    for f in FMUS {
        cmd.args(["-p", f.package]);
    }
    let status = cmd.status().map_err(|e| format!("could not run cargo: {e}"))?;
    if !status.success() {
        return Err(format!("cargo build of the FMU libraries failed ({status})"));
    }
    Ok(())
}

/// Write `IDENTIFIER.fmu` into `out_dir`, through a temporary file so that a failure leaves no
/// half-written archive.
pub fn pack(spec: &FmuSpec, library: &Path, out_dir: &Path) -> Result<PathBuf, String> {
    let info = spec.info;
    let binary = std::fs::read(library).map_err(|e| format!("cannot read {}: {e}", library.display()))?;
    let xml = model_description(info);
    let html = documentation_html(info, spec.documentation);
    let platform = platform_folder()?;
    let path = out_dir.join(format!("{}.fmu", info.model_identifier));
    write_archive(&path, |zip| {
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        zip.start_file("modelDescription.xml", opts)?;
        zip.write_all(xml.as_bytes())?;
        zip.add_directory("binaries/", opts)?;
        zip.add_directory(format!("binaries/{platform}/"), opts)?;
        zip.start_file(format!("binaries/{platform}/{}", fmu_library_file(info.model_identifier)), opts)?;
        zip.write_all(&binary)?;
        zip.add_directory("documentation/", opts)?;
        zip.start_file("documentation/index.html", opts)?;
        zip.write_all(html.as_bytes())?;
        Ok(())
    })?;
    Ok(path)
}

pub type Zip = zip::ZipWriter<std::fs::File>;

/// Write the zip archive `path` (creating its folder) through a temporary file renamed into
/// place at the end, so that a failure leaves no half-written archive and the old one intact.
pub fn write_archive(
    path: &Path,
    fill: impl FnOnce(&mut Zip) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), String> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.partial"));
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&tmp)?);
        fill(&mut zip)?;
        zip.finish()?.sync_all()?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(format!("cannot write {}: {e}", path.display()));
    }
    std::fs::rename(&tmp, path).map_err(|e| format!("cannot move {} into place: {e}", path.display()))
}

/// `ipc bundle [--out DIR]`.
pub fn run(args: &[String]) -> Result<(), String> {
    let mut out_dir = target_dir().join("fmu");
    let mut skip_build = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out_dir = PathBuf::from(it.next().ok_or("--out needs a directory")?),
            "--no-build" => skip_build = true,
            other => return Err(format!("ipc bundle: unknown option {other} (options: --out DIR, --no-build)")),
        }
    }
    if !skip_build {
        build_libraries()?;
    }
    for spec in FMUS {
        let lib = target_dir().join("release").join(cargo_library_file(spec.library));
        let path = pack(spec, &lib, &out_dir)?;
        println!("wrote {}", path.display());
    }
    let ssp = crate::ssp::write_closed_loop(&out_dir, &out_dir)?;
    println!("wrote {}", ssp.display());
    Ok(())
}

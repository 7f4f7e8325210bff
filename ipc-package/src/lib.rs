//! Packaging: the project's FMUs as standard FMI 2.0 archives ([`pack`]), and the closed loop as
//! an SSP 1.0 package with one SSV parameter set per case and controller ([`ssp`]). Every archive
//! is written through a temporary file and renamed into place, so a failure leaves the old one.

pub mod ssp;
pub mod ssv;

/// Why an archive could not be written; the old archive, if any, is left as it was.
#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error("no FMI 2.0 platform folder for {os}/{arch}")]
    Platform { os: &'static str, arch: &'static str },
    #[error("cannot read {}: {source}", .path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("cannot write {}: {message}", .path.display())]
    Write { path: PathBuf, message: String },
    /// The closed-loop package does not match the FMUs or the case table (the message says how).
    #[error("{0}")]
    Ssp(String),
}

use fmi2_export::description::model_description;
use fmi2_export::documentation::documentation_html;
use fmi2_export::variables::ModelInfo;
use std::io::Write;
use std::path::{Path, PathBuf};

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
        info: &ipc_plant_fmu::INFO,
        documentation: ipc_plant_fmu::DOCUMENTATION,
    },
    FmuSpec {
        package: "fmu-controller",
        library: "ipc_controller",
        info: &ipc_controller_fmu::INFO,
        documentation: ipc_controller_fmu::DOCUMENTATION,
    },
];

pub fn platform_folder() -> Result<&'static str, PackageError> {
    match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") => Ok("linux64"),
        ("linux", "x86") => Ok("linux32"),
        ("windows", "x86_64") => Ok("win64"),
        ("macos", _) => Ok("darwin64"),
        (os, arch) => Err(PackageError::Platform { os, arch }),
    }
}

/// File cargo writes for a cdylib named `library`.
pub fn cargo_library_file(library: &str) -> String {
    format!("{}{library}{}", std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX)
}

/// File name the standard requires inside the FMU: the model identifier, no prefix.
pub fn fmu_library_file(identifier: &str) -> String {
    format!("{identifier}{}", std::env::consts::DLL_SUFFIX)
}

/// Write `IDENTIFIER.fmu` into `out_dir`, through a temporary file so that a failure leaves no
/// half-written archive.
pub fn pack(spec: &FmuSpec, library: &Path, out_dir: &Path) -> Result<PathBuf, PackageError> {
    let info = spec.info;
    let binary = std::fs::read(library).map_err(|source| PackageError::Read { path: library.to_path_buf(), source })?;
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
) -> Result<(), PackageError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .map_err(|e| PackageError::Write { path: path.to_path_buf(), message: format!("cannot create {}: {e}", dir.display()) })?;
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
        return Err(PackageError::Write { path: path.to_path_buf(), message: e.to_string() });
    }
    std::fs::rename(&tmp, path)
        .map_err(|e| PackageError::Write { path: path.to_path_buf(), message: format!("cannot move it into place: {e}") })
}


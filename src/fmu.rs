//! `motodyn fmu`: an FMI 2.0 Co-Simulation archive of the plant, the scenario
//! plant or a controller (`crates/fmu`): `modelDescription.xml`,
//! `binaries/linux64/<modelIdentifier>.so` (the `motodyn-fmu` library) and
//! `resources/` (what the FMU is, its parameter, scenario and settings files).
//!
//! The model description is written from an instance made from the very
//! resources being packed, the way the FMU makes one at `fmi2Instantiate`, so
//! the two cannot disagree; a resource that does not load fails here first.

use anyhow::{Context, Result, bail};
use motodyn_control::settings::MpcSettings;
use motodyn_fmu::{ControllerChoice, FmuKind, package};
use motodyn_model::scenario::Scenario;
use motodyn_model::{ModelKind, Params};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What to package.
#[derive(Debug, Clone)]
pub struct FmuRequest {
    /// The plant model (`s` or `s3`); for a controller, the plant class it is
    /// designed for.
    pub model: ModelKind,
    /// A scenario file: the scenario plant, or a controller's scenario (the
    /// reference lowside if `None` for a controller).
    pub scenario: Option<PathBuf>,
    /// A controller settings file: the controller FMU.
    pub controller: Option<PathBuf>,
    /// Which controller.
    pub choice: ControllerChoice,
    /// The plant form's default parameter file (packed beside the shipped
    /// sets).
    pub params: Option<PathBuf>,
    /// The FMU binary (`libmotodyn_fmu.so`); found beside the executable if
    /// `None`.
    pub lib: Option<PathBuf>,
    /// The archive to write (`<modelIdentifier>.fmu`).
    pub out: PathBuf,
}

/// What was written.
#[derive(Debug, Clone)]
pub struct FmuWritten {
    /// The kind.
    pub kind: FmuKind,
    /// The model identifier.
    pub model_identifier: String,
    /// The GUID.
    pub guid: String,
    /// Variables.
    pub variables: usize,
    /// Archive size (bytes).
    pub bytes: u64,
}

/// The shared library of `crates/fmu`: `--lib`, `MOTODYN_FMU_LIB`, or the
/// newer of the one beside the running executable and the one in its `deps/`.
///
/// # Errors
/// Not found: the message says how to build it.
pub fn find_library(given: Option<&Path>) -> Result<PathBuf> {
    if let Some(p) = given {
        if p.is_file() {
            return Ok(p.to_path_buf());
        }
        bail!("--lib {}: no such file", p.display());
    }
    if let Some(p) = std::env::var_os("MOTODYN_FMU_LIB") {
        let p = PathBuf::from(p);
        if p.is_file() {
            return Ok(p);
        }
        bail!("MOTODYN_FMU_LIB={}: no such file", p.display());
    }
    let exe = std::env::current_exe().context("the running executable's path")?;
    // Beside the executable (`cargo build`) or in its deps/ (`cargo test`
    // builds it there only): the newer, so that an edit is never packed stale.
    let mut tried = Vec::new();
    let mut found: Option<(std::time::SystemTime, PathBuf)> = None;
    for dir in exe.ancestors().skip(1).take(2) {
        for sub in ["", "deps"] {
            let p = dir.join(sub).join("libmotodyn_fmu.so");
            if let Ok(m) = std::fs::metadata(&p).and_then(|m| m.modified())
                && found.as_ref().is_none_or(|(t, _)| m > *t)
            {
                found = Some((m, p.clone()));
            }
            tried.push(p.display().to_string());
        }
    }
    if let Some((_, p)) = found {
        return Ok(p);
    }
    bail!(
        "the FMU binary libmotodyn_fmu.so was not found (tried {}): build it with \
         `cargo build --release -p motodyn-fmu`, or give --lib",
        tried.join(", ")
    )
}

fn identifier_of(out: &Path) -> Result<String> {
    let stem = out
        .file_stem()
        .and_then(|s| s.to_str())
        .with_context(|| format!("--out {}: no file name", out.display()))?;
    if out.extension().and_then(|e| e.to_str()) != Some("fmu") {
        bail!("--out {}: the archive must end in .fmu", out.display());
    }
    let ok = stem
        .chars()
        .enumerate()
        .all(|(i, c)| c == '_' || c.is_ascii_alphabetic() || (i > 0 && c.is_ascii_digit()));
    if !ok || stem.is_empty() {
        bail!(
            "--out {}: the file name `{stem}` is the FMU's model identifier and must be a C identifier (letters, digits, _)",
            out.display()
        );
    }
    Ok(stem.to_string())
}

/// A scenario ready to pack: its parameter files beside it in `resources/`.
fn pack_scenario(path: &Path, files: &mut Vec<(String, Vec<u8>)>) -> Result<Scenario> {
    let mut scn = Scenario::load(path)?;
    let builtin = |n: &str| matches!(n, "bonci2017" | "bonci2017-paper-load");
    if !builtin(&scn.params) {
        let p = scn.load_params()?;
        files.push(("params.toml".into(), p.to_toml_string().into_bytes()));
        scn.params = "params.toml".into();
    }
    if let Some(b) = scn.controller.as_mut()
        && let Some(name) = b.params.clone()
        && !builtin(&name)
    {
        let dir = path.parent().unwrap_or(Path::new("."));
        let p = Params::load(dir.join(&name))?;
        files.push(("belief_params.toml".into(), p.to_toml_string().into_bytes()));
        b.params = Some("belief_params.toml".into());
    }
    Ok(scn)
}

/// Write the FMU.
///
/// # Errors
/// Bad files (the scenario, the settings, the parameters), the binary not
/// found, the archive not writable.
pub fn write(req: &FmuRequest) -> Result<FmuWritten> {
    let id = identifier_of(&req.out)?;
    let lib = find_library(req.lib.as_deref())?;
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    // A controller without a scenario gets the reference (`package::contents`).
    let scenario = match &req.scenario {
        Some(p) => Some(pack_scenario(p, &mut files)?),
        None => None,
    };
    let controller = match &req.controller {
        Some(c) => {
            MpcSettings::load(c)?;
            Some(std::fs::read(c).with_context(|| format!("--controller {}", c.display()))?)
        }
        None => None,
    };
    let params = match &req.params {
        Some(p) => {
            let name = p
                .file_name()
                .and_then(|n| n.to_str())
                .with_context(|| format!("--params {}: no file name", p.display()))?
                .to_string();
            Some((name, Params::load(p)?))
        }
        None => None,
    };
    let contents = package::contents(package::Request {
        identifier: id.clone(),
        model: req.model,
        scenario,
        controller,
        choice: req.choice,
        params,
        files,
    })
    .map_err(|f| anyhow::anyhow!("{}", f.message))?;
    // The resources as the FMU will see them, and an instance made from them.
    let stage = std::env::temp_dir().join(format!(
        "motodyn-fmu-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    let made = package::stage(&contents, &stage);
    let _ = std::fs::remove_dir_all(&stage);
    let xml = made.map_err(|f| anyhow::anyhow!("{}", f.message))?;
    let nvars = xml.matches("<ScalarVariable ").count();

    if let Some(dir) = req.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("--out {}", req.out.display()))?;
    }
    let so = std::fs::read(&lib).with_context(|| format!("the FMU binary {}", lib.display()))?;
    let file =
        std::fs::File::create(&req.out).with_context(|| format!("--out {}", req.out.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    zip.start_file("modelDescription.xml", opts)?;
    zip.write_all(xml.as_bytes())?;
    zip.add_directory("binaries/", opts)?;
    zip.add_directory("binaries/linux64/", opts)?;
    zip.start_file(
        format!("binaries/linux64/{id}.so"),
        opts.unix_permissions(0o755),
    )?;
    zip.write_all(&so)?;
    zip.add_directory("resources/", opts)?;
    for (n, b) in &contents.files {
        zip.start_file(format!("resources/{n}"), opts)?;
        zip.write_all(b)?;
    }
    zip.finish()?;
    let bytes = std::fs::metadata(&req.out)?.len();
    Ok(FmuWritten {
        kind: contents.config.kind,
        model_identifier: id,
        guid: contents.config.guid,
        variables: nvars,
        bytes,
    })
}

//! `cargo run --release -p packaging`: builds the release libraries of both FMUs and
//! writes `dist/<modelIdentifier>.fmu`. The model description and documentation are
//! written by each FMU crate's `describe` binary from its variable table, never by
//! loading the built library.

mod ssp;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use thiserror::Error;
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

#[derive(Debug, Error)]
enum PackagingError {
    #[error("{what}: {source}")]
    Io { what: String, source: std::io::Error },
    #[error("`{command}` failed with {status}")]
    Command {
        command: String,
        status: std::process::ExitStatus,
    },
    #[error("zip {path}: {source}")]
    Zip {
        path: PathBuf,
        source: zip::result::ZipError,
    },
}

fn io<T>(what: impl Into<String>, r: std::io::Result<T>) -> Result<T, PackagingError> {
    r.map_err(|source| PackagingError::Io {
        what: what.into(),
        source,
    })
}

struct Fmu {
    crate_name: &'static str,
    model_identifier: &'static str,
}

/// The cargo profile of the shipped binaries (see the workspace Cargo.toml).
const PROFILE: &str = "fmu";

const FMUS: [Fmu; 2] = [
    Fmu {
        crate_name: "fmu-plant",
        model_identifier: "HeavyVehicle7Dof",
    },
    Fmu {
        crate_name: "fmu-controller",
        model_identifier: "CfabcController",
    },
];

#[cfg(target_os = "linux")]
const PLATFORM: (&str, &str, &str) = ("linux64", "lib", "so");
#[cfg(target_os = "macos")]
const PLATFORM: (&str, &str, &str) = ("darwin64", "lib", "dylib");
#[cfg(target_os = "windows")]
const PLATFORM: (&str, &str, &str) = ("win64", "", "dll");

fn run(command: &mut Command) -> Result<(), PackagingError> {
    let text = format!("{command:?}");
    let status = io(format!("start {text}"), command.status())?;
    if status.success() {
        Ok(())
    } else {
        Err(PackagingError::Command { command: text, status })
    }
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

fn add_tree(zip: &mut ZipWriter<fs::File>, root: &Path, dir: &Path, archive: &Path) -> Result<(), PackagingError> {
    let options = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let mut entries: Vec<_> = io(format!("read {}", dir.display()), fs::read_dir(dir))?
        .collect::<Result<_, _>>()
        .map_err(|source| PackagingError::Io {
            what: format!("read {}", dir.display()),
            source,
        })?;
    entries.sort_by_key(|e| e.file_name());
    for entry in entries {
        let path = entry.path();
        let relative = path.strip_prefix(root).unwrap_or(&path);
        // FMI archives use '/' whatever the host's separator.
        let name = relative
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join("/");
        if path.is_dir() {
            add_tree(zip, root, &path, archive)?;
        } else {
            let bytes = io(format!("read {}", path.display()), fs::read(&path))?;
            zip.start_file(name, options).map_err(|source| PackagingError::Zip {
                path: archive.to_path_buf(),
                source,
            })?;
            io(format!("write {}", archive.display()), zip.write_all(&bytes))?;
        }
    }
    Ok(())
}

fn package(fmu: &Fmu, target: &Path, dist: &Path) -> Result<PathBuf, PackagingError> {
    let staging = target.join("fmu-staging").join(fmu.model_identifier);
    if staging.exists() {
        io(format!("clean {}", staging.display()), fs::remove_dir_all(&staging))?;
    }
    let describe = target.join(PROFILE).join(format!(
        "{}-describe{}",
        fmu.model_identifier,
        std::env::consts::EXE_SUFFIX
    ));
    run(Command::new(&describe).arg(&staging))?;

    let (platform, prefix, extension) = PLATFORM;
    let library = target
        .join(PROFILE)
        .join(format!("{prefix}{}.{extension}", fmu.crate_name.replace('-', "_")));
    let binaries = staging.join("binaries").join(platform);
    io(format!("create {}", binaries.display()), fs::create_dir_all(&binaries))?;
    io(
        format!("copy {}", library.display()),
        fs::copy(&library, binaries.join(format!("{}.{extension}", fmu.model_identifier))),
    )?;

    let archive = dist.join(format!("{}.fmu", fmu.model_identifier));
    let file = io(format!("create {}", archive.display()), fs::File::create(&archive))?;
    let mut zip = ZipWriter::new(file);
    add_tree(&mut zip, &staging, &staging, &archive)?;
    zip.finish().map_err(|source| PackagingError::Zip {
        path: archive.clone(),
        source,
    })?;
    Ok(archive)
}

fn main() -> ExitCode {
    let root = workspace_root();
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let dist = root.join("dist");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut build = Command::new(cargo);
    build.current_dir(&root).args(["build", "--profile", PROFILE]);
    for fmu in &FMUS {
        build.args(["-p", fmu.crate_name]);
    }
    let result = run(&mut build)
        .and_then(|()| io(format!("create {}", dist.display()), fs::create_dir_all(&dist)))
        .and_then(|()| {
            FMUS.iter()
                .map(|fmu| package(fmu, &target, &dist))
                .collect::<Result<Vec<_>, _>>()
        })
        .and_then(|archives| ssp::write(&target, &dist, archives));
    match result {
        Ok(archives) => {
            for a in archives {
                println!("wrote {}", a.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("packaging: {e}");
            ExitCode::FAILURE
        }
    }
}

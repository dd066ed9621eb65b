//! The platforms the FMUs are built for, their FMI 2.0 and FMI 3.0 folder names, and the
//! check that a cross toolchain (Rust standard library and linker) is there before
//! anything is built: a missing one is reported in one line with the command that adds
//! it, instead of as a linker error deep in a cargo log.

use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Os {
    Linux,
    Windows,
    Mac,
}

#[derive(Debug)]
pub struct Platform {
    pub triple: &'static str,
    /// FMI 2.0 `binaries/` folder; `None` where FMI 2.0 defines none (ARM).
    pub fmi2: Option<&'static str>,
    /// FMI 3.0 `binaries/` folder (`<arch>-<os>`).
    pub fmi3: &'static str,
    pub os: Os,
    /// The cross linker, as `.cargo/config.toml` sets it; `None` for a platform that is
    /// only ever built natively here or with zig.
    pub linker: Option<&'static str>,
    /// Cross-built with `cargo zigbuild` (zig links, with its own macOS libSystem stubs:
    /// no Apple SDK needed) instead of `cargo build` and a gcc cross linker.
    pub zig: bool,
    /// How to install that linker, or cargo-zigbuild and zig.
    pub linker_install: &'static str,
    /// Built by default (when not the host: cross-built if its toolchain is there).
    pub shipped: bool,
}

impl Platform {
    /// The file cargo writes for the cdylib of `crate_name`.
    pub fn library_file(&self, crate_name: &str) -> String {
        let stem = crate_name.replace('-', "_");
        match self.os {
            Os::Linux => format!("lib{stem}.so"),
            Os::Mac => format!("lib{stem}.dylib"),
            Os::Windows => format!("{stem}.dll"),
        }
    }

    /// The extension of the library inside the FMU (`<modelIdentifier>.<ext>`).
    pub fn extension(&self) -> &'static str {
        match self.os {
            Os::Linux => "so",
            Os::Mac => "dylib",
            Os::Windows => "dll",
        }
    }

    /// The name in messages: its FMI folder names, `win64 (x86_64-windows)`.
    pub fn label(&self) -> String {
        match self.fmi2 {
            Some(fmi2) => format!("{fmi2} ({})", self.fmi3),
            None => self.fmi3.to_string(),
        }
    }

    /// The environment variable cargo reads the linker of this target from.
    pub fn linker_variable(&self) -> String {
        format!(
            "CARGO_TARGET_{}_LINKER",
            self.triple.to_ascii_uppercase().replace(['-', '.'], "_")
        )
    }
}

/// cargo-zigbuild and zig both come from PyPI (the `ziglang` package is zig itself).
const ZIG_INSTALL: &str = "python3 -m pip install ziglang cargo-zigbuild";

pub const PLATFORMS: [Platform; 5] = [
    Platform {
        triple: "x86_64-unknown-linux-gnu",
        fmi2: Some("linux64"),
        fmi3: "x86_64-linux",
        os: Os::Linux,
        linker: None,
        zig: false,
        linker_install: "",
        shipped: true,
    },
    Platform {
        triple: "x86_64-pc-windows-gnu",
        fmi2: Some("win64"),
        fmi3: "x86_64-windows",
        os: Os::Windows,
        linker: Some("x86_64-w64-mingw32-gcc"),
        zig: false,
        linker_install: "sudo apt-get install gcc-mingw-w64-x86-64",
        shipped: true,
    },
    Platform {
        triple: "aarch64-unknown-linux-gnu",
        fmi2: None,
        fmi3: "aarch64-linux",
        os: Os::Linux,
        linker: Some("aarch64-linux-gnu-gcc"),
        zig: false,
        linker_install: "sudo apt-get install gcc-aarch64-linux-gnu libc6-dev-arm64-cross",
        shipped: true,
    },
    // Cross-built with zig; never run here, only checked (tests/platforms/macos.sh).
    Platform {
        triple: "x86_64-apple-darwin",
        fmi2: Some("darwin64"),
        fmi3: "x86_64-darwin",
        os: Os::Mac,
        linker: None,
        zig: true,
        linker_install: ZIG_INSTALL,
        shipped: true,
    },
    Platform {
        triple: "aarch64-apple-darwin",
        fmi2: None,
        fmi3: "aarch64-darwin",
        os: Os::Mac,
        linker: None,
        zig: true,
        linker_install: ZIG_INSTALL,
        shipped: true,
    },
];

pub fn by_triple(triple: &str) -> Option<&'static Platform> {
    PLATFORMS.iter().find(|p| p.triple == triple)
}

/// What the Rust toolchain in use can build: its host and the targets whose standard
/// library is installed.
#[derive(Debug)]
pub struct Toolchain {
    pub host: String,
    sysroot: PathBuf,
}

impl Toolchain {
    /// Asks `rustc` (the one cargo uses: `$RUSTC` or the one on PATH, run in the
    /// workspace so a toolchain override applies) for its host and sysroot.
    pub fn probe(root: &Path) -> Result<Toolchain, String> {
        let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
        let ask = |args: &[&str]| -> Result<String, String> {
            let output = Command::new(&rustc)
                .args(args)
                .current_dir(root)
                .output()
                .map_err(|e| format!("cannot run {rustc:?}: {e}"))?;
            if !output.status.success() {
                return Err(format!("`{rustc:?} {}` failed with {}", args.join(" "), output.status));
            }
            String::from_utf8(output.stdout).map_err(|_| format!("`{rustc:?} {}` printed non-UTF-8", args.join(" ")))
        };
        let version = ask(&["-vV"])?;
        let host = version
            .lines()
            .find_map(|l| l.strip_prefix("host: "))
            .map(|h| h.trim().to_string())
            .ok_or_else(|| "`rustc -vV` names no host".to_string())?;
        let sysroot = PathBuf::from(ask(&["--print", "sysroot"])?.trim());
        Ok(Toolchain { host, sysroot })
    }

    /// Whether the standard library for `triple` is installed (what `rustup target add`
    /// adds): a `libstd-*.rlib` in the sysroot's `lib/rustlib/<triple>/lib`.
    pub fn has_std(&self, triple: &str) -> bool {
        let dir = self.sysroot.join("lib").join("rustlib").join(triple).join("lib");
        std::fs::read_dir(dir).is_ok_and(|entries| {
            entries.flatten().any(|e| {
                let name = e.file_name();
                let name = name.to_string_lossy();
                name.starts_with("libstd-") && name.ends_with(".rlib")
            })
        })
    }
}

/// `program` as cargo would start it: a path if it has a separator, else the first
/// match on PATH.
pub fn find_program(program: &str) -> Option<PathBuf> {
    // On Windows `gcc` is found as `gcc.exe`, as CreateProcess would.
    let candidates = |p: PathBuf| {
        let mut exe = p.clone().into_os_string();
        exe.push(std::env::consts::EXE_SUFFIX);
        [p, PathBuf::from(exe)]
    };
    if program.contains(std::path::MAIN_SEPARATOR) || program.contains('/') {
        return candidates(PathBuf::from(program))
            .into_iter()
            .find(|p| is_executable(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| candidates(dir.join(program)))
        .find(|p| is_executable(p))
}

#[cfg(unix)]
fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

#[cfg(not(unix))]
fn is_executable(path: &Path) -> bool {
    path.is_file()
}

/// The programs a cross build of `platform` needs besides its Rust standard library;
/// `None` if none is configured.
fn programs<'a>(platform: &'a Platform, linker_override: Option<&'a str>) -> Option<Vec<&'a str>> {
    if platform.zig {
        return Some(vec!["cargo-zigbuild", "zig"]);
    }
    linker_override.or(platform.linker).map(|l| vec![l])
}

/// zig as cargo-zigbuild finds it: `$CARGO_ZIGBUILD_ZIG_PATH`, `zig` on PATH, or the
/// `ziglang` Python package (`python3 -m ziglang`).
pub fn find_zig() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("CARGO_ZIGBUILD_ZIG_PATH") {
        return Some(PathBuf::from(path));
    }
    find_program("zig").or_else(|| {
        let python = find_program("python3")?;
        let status = Command::new(&python)
            .args(["-c", "import ziglang"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .ok()?;
        status.success().then_some(python)
    })
}

/// zig as `find_zig` found it, ready for zig's own arguments: the program, or the Python
/// whose `ziglang` package it is (`python3 -m ziglang`).
fn zig_command(zig: &Path) -> Command {
    let mut command = Command::new(zig);
    if zig
        .file_stem()
        .is_some_and(|s| s.to_string_lossy().starts_with("python"))
    {
        command.args(["-m", "ziglang"]);
    }
    command
}

/// The macOS SDK zig brings along, `<zig lib dir>/libc/darwin`: the libSystem stubs it links
/// every macOS library against, and an SDKSettings.json. rustc wants an SDK for each macOS
/// link (`$SDKROOT`, else it runs `xcrun --show-sdk-path`, which a Linux host does not have,
/// and warns); this is the one the link uses. `None` if zig does not say where its lib dir
/// is or it has no such folder.
pub fn zig_macos_sdk(zig: &Path) -> Option<PathBuf> {
    let cwd = std::env::current_dir().ok()?;
    let output = zig_command(zig).arg("env").current_dir(&cwd).output().ok()?;
    if !output.status.success() {
        return None;
    }
    let lib_dir = quoted_value(&String::from_utf8(output.stdout).ok()?, "lib_dir")?;
    // zig prints it relative to the folder it runs in (0.15 on) or absolute (before)
    let sdk = cwd.join(lib_dir).join("libc").join("darwin");
    sdk.join("libSystem.tbd").is_file().then_some(sdk)
}

/// The string after `key` in `zig env`'s output: JSON (`"lib_dir": "..."`, zig before 0.15)
/// or ZON (`.lib_dir = "..."`), both with backslashes escaped.
fn quoted_value(text: &str, key: &str) -> Option<String> {
    let rest = &text[text.find(key)? + key.len()..];
    // past JSON's closing quote of the key and the `:` or `=`, to the value's opening quote
    let rest = rest.strip_prefix('"').unwrap_or(rest);
    let rest = rest.trim_start_matches(|c: char| c == ':' || c == '=' || c.is_whitespace());
    let rest = rest.strip_prefix('"')?;
    let mut value = String::new();
    let mut chars = rest.chars();
    loop {
        match chars.next()? {
            '"' => return Some(value),
            '\\' => value.push(chars.next()?),
            c => value.push(c),
        }
    }
}

/// Why `platform` cannot be cross-built, as one line naming it and the command that fixes
/// it; `None` if its toolchain is complete. `linker_override` is the value of the
/// platform's `CARGO_TARGET_<TRIPLE>_LINKER`, which wins over `.cargo/config.toml` as in
/// cargo.
pub fn missing_toolchain(
    platform: &Platform,
    has_std: bool,
    linker_override: Option<&str>,
    find: impl Fn(&str) -> Option<PathBuf>,
) -> Option<String> {
    let line = |problem: String, fix: String| {
        Some(format!(
            "{} binaries not built: {problem}; add with: {fix}",
            platform.label()
        ))
    };
    let std_fix = format!("rustup target add {}", platform.triple);
    let Some(programs) = programs(platform, linker_override) else {
        let variable = platform.linker_variable();
        return line(
            format!("no cross linker is configured for {}", platform.triple),
            match has_std {
                true => format!("set {variable} to one"),
                false => format!("{std_fix} and set {variable} to a cross linker"),
            },
        );
    };
    let absent: Vec<&str> = programs.into_iter().filter(|p| find(p).is_none()).collect();
    let absent_text = match platform.zig {
        true => format!("{} not found", absent.join(" and ")),
        false => format!("linker {} not found", absent.join(" ")),
    };
    let tool_fix = match (platform.zig, linker_override) {
        (false, Some(l)) => format!("install {l} or correct {}", platform.linker_variable()),
        _ => platform.linker_install.to_string(),
    };
    let no_std = format!("the Rust standard library for {} is not installed", platform.triple);
    match (has_std, absent.is_empty()) {
        (true, true) => None,
        (true, false) => line(absent_text, tool_fix),
        (false, true) => line(no_std, std_fix),
        (false, false) => line(
            format!("{no_std} and {absent_text}"),
            format!("{std_fix} && {tool_fix}"),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn windows() -> &'static Platform {
        by_triple("x86_64-pc-windows-gnu").expect("in the table")
    }

    #[test]
    fn zig_env_names_its_lib_dir_in_zon_and_in_json() {
        let zon =
            ".{\n    .zig_exe = \"/z/zig\",\n    .lib_dir = \"target/z/lib\",\n    .std_dir = \"target/z/lib/std\",\n";
        assert_eq!(quoted_value(zon, "lib_dir").as_deref(), Some("target/z/lib"));
        let json = r#"{"zig_exe": "C:\\z\\zig.exe", "lib_dir": "C:\\z\\lib", "std_dir": "C:\\z\\lib\\std"}"#;
        assert_eq!(quoted_value(json, "lib_dir").as_deref(), Some(r"C:\z\lib"));
        assert_eq!(quoted_value("{\"zig_exe\": \"/z/zig\"}", "lib_dir"), None);
        assert_eq!(quoted_value(".lib_dir = \"unterminated", "lib_dir"), None);
    }

    #[test]
    fn folder_names_follow_the_fmi_standards() {
        let linux = by_triple("x86_64-unknown-linux-gnu").expect("in the table");
        assert_eq!((linux.fmi2, linux.fmi3), (Some("linux64"), "x86_64-linux"));
        assert_eq!((windows().fmi2, windows().fmi3), (Some("win64"), "x86_64-windows"));
        let arm = by_triple("aarch64-unknown-linux-gnu").expect("in the table");
        // FMI 2.0 names no ARM platform.
        assert_eq!((arm.fmi2, arm.fmi3), (None, "aarch64-linux"));
        assert_eq!(windows().library_file("fmu-plant"), "fmu_plant.dll");
        assert_eq!(arm.library_file("fmu-plant"), "libfmu_plant.so");
    }

    #[test]
    fn the_linkers_are_the_ones_cargo_config_sets() {
        let config = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.cargo/config.toml"))
            .expect("read .cargo/config.toml");
        for p in PLATFORMS.iter().filter(|p| p.linker.is_some() && !p.zig) {
            let section = format!("[target.{}]", p.triple);
            let body = config
                .split(&section)
                .nth(1)
                .and_then(|rest| rest.split("\n[").next())
                .unwrap_or_else(|| panic!("{section} missing in .cargo/config.toml"));
            let line = format!("linker = \"{}\"", p.linker.unwrap_or_default());
            assert!(body.contains(&line), "{section} lacks `{line}`");
        }
    }

    #[test]
    fn a_complete_toolchain_is_not_reported() {
        assert_eq!(
            missing_toolchain(windows(), true, None, |_| Some(PathBuf::from("/usr/bin/x"))),
            None
        );
    }

    #[test]
    fn a_missing_piece_is_one_line_with_the_command_that_adds_it() {
        let found = |_: &str| Some(PathBuf::from("/usr/bin/x"));
        let not_found = |_: &str| None;
        let no_std = missing_toolchain(windows(), false, None, found).expect("reported");
        assert!(no_std.starts_with("win64 (x86_64-windows)"), "{no_std}");
        assert!(
            no_std.ends_with("add with: rustup target add x86_64-pc-windows-gnu"),
            "{no_std}"
        );
        let no_linker = missing_toolchain(windows(), true, None, not_found).expect("reported");
        assert!(
            no_linker.contains("linker x86_64-w64-mingw32-gcc not found"),
            "{no_linker}"
        );
        assert!(
            no_linker.ends_with("sudo apt-get install gcc-mingw-w64-x86-64"),
            "{no_linker}"
        );
        let neither = missing_toolchain(windows(), false, None, not_found).expect("reported");
        assert!(
            neither.ends_with("rustup target add x86_64-pc-windows-gnu && sudo apt-get install gcc-mingw-w64-x86-64"),
            "{neither}"
        );
        for line in [no_std, no_linker, neither] {
            assert!(!line.contains('\n'));
        }
    }

    #[test]
    fn macos_is_built_with_zig_and_says_how_to_get_it() {
        let mac = by_triple("aarch64-apple-darwin").expect("in the table");
        assert_eq!((mac.fmi2, mac.fmi3), (None, "aarch64-darwin"));
        assert_eq!(by_triple("x86_64-apple-darwin").and_then(|p| p.fmi2), Some("darwin64"));
        let only_zig_missing = |p: &str| (p != "zig").then(|| PathBuf::from("/usr/bin/x"));
        let line = missing_toolchain(mac, true, Some("ignored-gcc"), only_zig_missing).expect("zig is missing");
        assert!(line.contains("zig not found"), "{line}");
        assert!(
            line.ends_with("python3 -m pip install ziglang cargo-zigbuild"),
            "{line}"
        );
        assert_eq!(missing_toolchain(mac, true, None, |_| Some(PathBuf::from("/x"))), None);
    }

    #[test]
    fn a_linker_override_is_the_one_looked_for() {
        let line = missing_toolchain(windows(), true, Some("my-gcc"), |l| {
            (l != "my-gcc").then(|| PathBuf::from("/usr/bin/x"))
        })
        .expect("my-gcc is missing");
        assert!(line.contains("linker my-gcc not found"), "{line}");
        assert!(line.contains("CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER"), "{line}");
    }

    #[test]
    fn the_running_toolchain_has_its_host_standard_library() {
        let toolchain = Toolchain::probe(Path::new(env!("CARGO_MANIFEST_DIR"))).expect("rustc answers");
        assert!(toolchain.has_std(&toolchain.host), "{toolchain:?}");
        assert!(!toolchain.has_std("no-such-target"));
    }
}

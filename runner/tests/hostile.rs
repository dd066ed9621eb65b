//! Hostile FMUs through the `cosim-run` binary: entries that climb out of the folder,
//! absolute paths, symbolic links, an archive that expands past the cap, too many
//! entries, a model description with a DOCTYPE (entity expansion) and a truncated one.
//! Each is the packaged plant with one thing changed, so the refusal is the hostile
//! part's doing; each must end with exit code 1 and one stderr line naming the entry
//! or file and the reason, with nothing written outside the temporary folder and that
//! folder gone afterwards.

mod common;

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

/// A scratch folder per test: `tmp/` is the runner's TMPDIR, `cwd/` its working
/// directory, and the FMUs are written beside them.
struct Sandbox {
    dir: tempfile::TempDir,
}

impl Sandbox {
    fn new() -> Self {
        let dir = tempfile::Builder::new()
            .prefix("hostile-")
            .tempdir_in(common::target_dir("native-master/hostile"))
            .unwrap_or_else(|e| panic!("cannot create a sandbox: {e}"));
        for sub in ["tmp", "cwd", "fmus"] {
            fs::create_dir(dir.path().join(sub)).unwrap_or_else(|e| panic!("{sub}: {e}"));
        }
        Sandbox { dir }
    }

    fn root(&self) -> &Path {
        self.dir.path()
    }

    fn tmp(&self) -> PathBuf {
        self.root().join("tmp")
    }

    /// The packaged `base` FMU rewritten into `fmus/name`: its entries copied as they
    /// are (no recompression) except those in `drop`, with `first` written before them
    /// and `last` after.
    fn variant(
        &self,
        name: &str,
        base: &Path,
        drop: &[&str],
        first: impl FnOnce(&mut ZipWriter<File>),
        last: impl FnOnce(&mut ZipWriter<File>),
    ) -> PathBuf {
        let path = self.root().join("fmus").join(name);
        let file = File::create(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut out = ZipWriter::new(file);
        first(&mut out);
        let source = File::open(base).unwrap_or_else(|e| panic!("{}: {e}", base.display()));
        let mut zip = zip::ZipArchive::new(source).unwrap_or_else(|e| panic!("{}: {e}", base.display()));
        for i in 0..zip.len() {
            let entry = zip
                .by_index_raw(i)
                .unwrap_or_else(|e| panic!("{}: {e}", base.display()));
            if drop.contains(&entry.name()) {
                continue;
            }
            out.raw_copy_file(entry).unwrap_or_else(|e| panic!("copy: {e}"));
        }
        last(&mut out);
        out.finish().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        path
    }

    /// Runs `cosim-run PLANT CONTROLLER --stop-time 0.01 EXTRA` with TMPDIR and the
    /// working directory in the sandbox, under a file-size limit of `fsize` bytes when
    /// given (a write past it kills the process with SIGXFSZ). Returns the exit code
    /// (None: killed by a signal) and stderr.
    fn run(&self, plant: &Path, extra: &[&str], fsize: Option<u64>) -> (Option<i32>, String) {
        let controller = common::dist(common::CONTROLLER);
        let exe = env!("CARGO_BIN_EXE_cosim-run");
        let mut command = match fsize {
            Some(bytes) => {
                // POSIX ulimit -f counts 512-byte blocks.
                let mut c = Command::new("sh");
                c.arg("-c")
                    .arg(format!("ulimit -f {} && exec \"$0\" \"$@\"", bytes.div_ceil(512)))
                    .arg(exe);
                c
            }
            None => Command::new(exe),
        };
        let out = command
            .arg(plant)
            .arg(&controller)
            .args(["--stop-time", "0.01"])
            .args(extra)
            .env("TMPDIR", self.tmp())
            .current_dir(self.root().join("cwd"))
            .output()
            .unwrap_or_else(|e| panic!("cannot start cosim-run: {e}"));
        (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
    }

    /// Every path in the sandbox except the FMUs, relative to it.
    fn written(&self) -> Vec<String> {
        fn walk(dir: &Path, root: &Path, found: &mut Vec<String>) {
            let items = fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
            for item in items {
                let path = item.unwrap_or_else(|e| panic!("{}: {e}", dir.display())).path();
                let rel = path.strip_prefix(root).unwrap_or(&path).display().to_string();
                if rel.starts_with("fmus") {
                    continue;
                }
                found.push(rel);
                if path.is_dir() && !path.is_symlink() {
                    walk(&path, root, found);
                }
            }
        }
        let mut found = Vec::new();
        walk(self.root(), self.root(), &mut found);
        found.sort();
        found
    }

    /// Runs `plant`, expects the refusal: exit code 1, one stderr line holding every
    /// one of `want`, and nothing left but the two empty folders.
    fn refused(&self, plant: &Path, extra: &[&str], want: &[&str]) -> String {
        let (code, stderr) = self.run(plant, extra, None);
        self.check_refusal(plant, code, &stderr, want);
        stderr
    }

    fn check_refusal(&self, plant: &Path, code: Option<i32>, stderr: &str, want: &[&str]) {
        let name = plant.display();
        assert_eq!(code, Some(1), "{name}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{name}: not one line: {stderr:?}");
        assert!(stderr.starts_with("cosim-run: error: "), "{name}: {stderr}");
        for w in want {
            assert!(stderr.contains(w), "{name}: '{w}' missing in: {stderr}");
        }
        assert_eq!(self.written(), ["cwd", "tmp"], "{name}: files left or written outside");
    }
}

fn plant2() -> PathBuf {
    common::dist(common::PLANT)
}

fn plant3() -> PathBuf {
    common::dist3(common::PLANT)
}

fn none(_: &mut ZipWriter<File>) {}

fn add_file<'a>(name: &str, data: &'a [u8]) -> impl FnOnce(&mut ZipWriter<File>) + 'a {
    let name = name.to_owned();
    move |zip| {
        zip.start_file(name.as_str(), SimpleFileOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        zip.write_all(data).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn the_repacked_plant_runs() {
    // The control: the variants below differ from this only by their hostile part.
    for base in [plant2(), plant3()] {
        let sandbox = Sandbox::new();
        let fmu = sandbox.variant("same.fmu", &base, &[], none, none);
        let (code, stderr) = sandbox.run(&fmu, &[], None);
        assert_eq!(code, Some(0), "{}: {stderr}", base.display());
        assert_eq!(sandbox.written(), ["cwd", "tmp"], "{}", base.display());
    }
}

#[test]
fn entries_that_climb_out_are_refused_before_anything_is_written() {
    for base in [plant2(), plant3()] {
        let sandbox = Sandbox::new();
        // From TMPDIR/cosim-run-XXXX, ../../escaped.txt is the sandbox itself.
        let fmu = sandbox.variant(
            "climb.fmu",
            &base,
            &[],
            none,
            add_file("resources/../../../escaped.txt", b"out"),
        );
        sandbox.refused(
            &fmu,
            &[],
            &[
                &fmu.display().to_string(),
                "refused entry 'resources/../../../escaped.txt'",
                "'..' component",
            ],
        );

        let target = sandbox.root().join("absolute.txt");
        let entry = target.display().to_string();
        let fmu = sandbox.variant("absolute.fmu", &base, &[], add_file(&entry, b"out"), none);
        sandbox.refused(&fmu, &[], &[&format!("refused entry '{entry}'"), "an absolute path"]);

        let fmu = sandbox.variant(
            "backslash.fmu",
            &base,
            &[],
            none,
            add_file("resources\\..\\..\\escaped.txt", b"out"),
        );
        sandbox.refused(
            &fmu,
            &[],
            &["refused entry 'resources\\..\\..\\escaped.txt'", "backslash"],
        );

        let fmu = sandbox.variant("drive.fmu", &base, &[], none, add_file("C:/escaped.txt", b"out"));
        sandbox.refused(&fmu, &[], &["refused entry 'C:/escaped.txt'", "drive prefix"]);
    }
}

#[test]
fn a_symlink_entry_is_refused() {
    let sandbox = Sandbox::new();
    // The classic: a link to a folder outside, then a file written through it.
    let outside = sandbox.root().display().to_string();
    let fmu = sandbox.variant("link.fmu", &plant2(), &[], none, |zip| {
        zip.add_symlink("resources/out", outside.as_str(), SimpleFileOptions::default())
            .unwrap_or_else(|e| panic!("symlink: {e}"));
        add_file("resources/out/escaped.txt", b"out")(zip);
    });
    sandbox.refused(&fmu, &[], &["refused entry 'resources/out'", "a symbolic link"]);
}

/// Packs bits the way deflate does: fields from the least significant bit, Huffman codes
/// from their most significant bit.
#[derive(Default)]
struct Bits {
    bytes: Vec<u8>,
    used: u32,
}

impl Bits {
    fn push(&mut self, bit: bool) {
        if self.used % 8 == 0 {
            self.bytes.push(0);
        }
        if bit {
            if let Some(last) = self.bytes.last_mut() {
                *last |= 1 << (self.used % 8);
            }
        }
        self.used += 1;
    }

    fn field(&mut self, value: u32, bits: u32) {
        (0..bits).for_each(|i| self.push(value >> i & 1 == 1));
    }

    fn code(&mut self, code: u32, bits: u32) {
        (0..bits).rev().for_each(|i| self.push(code >> i & 1 == 1));
    }
}

/// A raw deflate stream of `1 + 258 * runs` zero bytes: one block with the fixed codes,
/// a literal 0, then `runs` copies of length 258 at distance 1 (13 bits for 258 bytes).
/// Compressing the zeros with the zip crate takes seconds in a debug build.
fn deflated_zeros(runs: usize) -> Vec<u8> {
    let mut bits = Bits::default();
    bits.field(1, 1); // BFINAL
    bits.field(1, 2); // BTYPE 01: fixed Huffman codes
    bits.code(0x30, 8); // literal 0
    for _ in 0..runs {
        bits.code(0xc5, 8); // length code 285: 258 bytes
        bits.code(0, 5); // distance code 0: 1 byte back
    }
    bits.code(0, 7); // end of block
    bits.bytes
}

/// `mat` (32 columns over GF(2)) times `vec`.
fn gf2_times(mat: &[u32; 32], vec: u32) -> u32 {
    (0..32).filter(|i| vec >> i & 1 == 1).fold(0, |sum, i| sum ^ mat[i])
}

fn gf2_square(mat: &[u32; 32]) -> [u32; 32] {
    std::array::from_fn(|i| gf2_times(mat, mat[i]))
}

/// CRC-32 (the zip polynomial) of `n` zero bytes. A zero byte changes the register
/// linearly, so `n` of them are a matrix power (as zlib's crc32_combine does it):
/// milliseconds, where feeding 64 MiB through a debug build takes seconds.
fn crc32_of_zeros(n: usize) -> u32 {
    // One zero bit: shift right, folding in the polynomial when bit 0 falls out.
    let mut op: [u32; 32] = std::array::from_fn(|i| if i == 0 { 0xedb8_8320 } else { 1 << (i - 1) });
    for _ in 0..3 {
        op = gf2_square(&op); // 2, 4, 8 bits: one byte
    }
    let (mut crc, mut n) = (0xffff_ffffu32, n);
    while n > 0 {
        if n & 1 == 1 {
            crc = gf2_times(&op, crc);
        }
        op = gf2_square(&op);
        n >>= 1;
    }
    !crc
}

/// A one-entry zip holding `data` (deflated, of `size` bytes unpacked, checksum `crc`)
/// as `name`, written field by field, to be copied raw into an FMU.
fn one_entry_zip(name: &str, data: &[u8], size: u32, crc: u32) -> Vec<u8> {
    let csize = u32::try_from(data.len()).unwrap_or(u32::MAX);
    let name_len = u16::try_from(name.len()).unwrap_or(u16::MAX);
    let common = |z: &mut Vec<u8>| {
        z.extend(20u16.to_le_bytes()); // version needed: 2.0
        z.extend(0u16.to_le_bytes()); // flags
        z.extend(8u16.to_le_bytes()); // deflate
        z.extend(0u16.to_le_bytes()); // time
        z.extend(0x21u16.to_le_bytes()); // date: 1980-01-01
        z.extend(crc.to_le_bytes());
        z.extend(csize.to_le_bytes());
        z.extend(size.to_le_bytes());
        z.extend(name_len.to_le_bytes());
        z.extend(0u16.to_le_bytes()); // extra field length
    };
    let mut z = Vec::new();
    z.extend(0x0403_4b50u32.to_le_bytes());
    common(&mut z);
    z.extend(name.as_bytes());
    z.extend(data);
    let central = z.len();
    z.extend(0x0201_4b50u32.to_le_bytes());
    z.extend(0x0314u16.to_le_bytes()); // made by: unix, 2.0
    common(&mut z);
    z.extend(0u16.to_le_bytes()); // comment length
    z.extend(0u16.to_le_bytes()); // disk
    z.extend(0u16.to_le_bytes()); // internal attributes
    z.extend((0o100_644u32 << 16).to_le_bytes()); // a regular file
    z.extend(0u32.to_le_bytes()); // local header at 0
    z.extend(name.as_bytes());
    let central_len = z.len() - central;
    z.extend(0x0605_4b50u32.to_le_bytes());
    z.extend(0u16.to_le_bytes());
    z.extend(0u16.to_le_bytes());
    z.extend(1u16.to_le_bytes());
    z.extend(1u16.to_le_bytes());
    z.extend(u32::try_from(central_len).unwrap_or(u32::MAX).to_le_bytes());
    z.extend(u32::try_from(central).unwrap_or(u32::MAX).to_le_bytes());
    z.extend(0u16.to_le_bytes()); // comment length
    z
}

#[test]
fn the_handmade_zero_entry_unpacks_to_zeros() {
    // The bomb below is only as good as its entry: check it is a valid one.
    let runs = 1000;
    let size = 1 + 258 * runs;
    let data = deflated_zeros(runs);
    let zip = one_entry_zip("z", &data, size as u32, crc32_of_zeros(size));
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(zip)).unwrap_or_else(|e| panic!("{e}"));
    let mut unpacked = Vec::new();
    std::io::Read::read_to_end(
        &mut archive.by_index(0).unwrap_or_else(|e| panic!("{e}")),
        &mut unpacked,
    )
    .unwrap_or_else(|e| panic!("the checksum or the stream is wrong: {e}"));
    assert_eq!(unpacked.len(), size);
    assert!(unpacked.iter().all(|&b| b == 0));
    assert!(data.len() < size / 150, "{} bytes deflated", data.len());
}

#[test]
fn an_archive_that_expands_past_the_cap_is_stopped_while_it_unpacks() {
    const CAP: u64 = 8 << 20;
    // 64 MiB of zeros, give or take the 258-byte granularity, deflated to 0.4 MB.
    let runs = (64 << 20) / 258;
    let size = 1 + 258 * runs;
    let data = deflated_zeros(runs);
    let zeros = one_entry_zip("resources/zeros.bin", &data, size as u32, crc32_of_zeros(size));
    let mut zeros = zip::ZipArchive::new(std::io::Cursor::new(zeros)).unwrap_or_else(|e| panic!("{e}"));
    let sandbox = Sandbox::new();
    // First in the archive, so it is the first file written and the whole cap is its own.
    let fmu = sandbox.variant(
        "bomb.fmu",
        &plant2(),
        &[],
        |zip| {
            let entry = zeros.by_index_raw(0).unwrap_or_else(|e| panic!("{e}"));
            zip.raw_copy_file(entry).unwrap_or_else(|e| panic!("zeros: {e}"));
        },
        none,
    );
    let grown = fs::metadata(&fmu).map_or(0, |m| m.len()) - fs::metadata(plant2()).map_or(0, |m| m.len());
    assert!(grown < 1 << 20, "64 MiB of zeros took {grown} bytes");
    // Writing one byte past CAP + 64 KiB into any file kills the runner (SIGXFSZ), so
    // exit code 1 proves it stopped writing the 64 MiB entry near the cap.
    let limit = CAP + (64 << 10);
    let (code, stderr) = sandbox.run(&fmu, &["--max-unpacked-size", "8MiB"], Some(limit));
    sandbox.check_refusal(
        &fmu,
        code,
        &stderr,
        &[
            &fmu.display().to_string(),
            "unpacks to more than 8388608 bytes",
            "entry 'resources/zeros.bin'",
            "--max-unpacked-size",
        ],
    );
}

#[test]
fn too_many_entries_are_refused() {
    let sandbox = Sandbox::new();
    let fmu = sandbox.variant("many.fmu", &plant2(), &[], none, |zip| {
        let options = SimpleFileOptions::default().compression_method(CompressionMethod::Stored);
        for i in 0..100_000 {
            zip.start_file(format!("r/{i}"), options)
                .unwrap_or_else(|e| panic!("entry {i}: {e}"));
        }
    });
    sandbox.refused(&fmu, &[], &[&fmu.display().to_string(), "more than 100000 entries"]);
}

#[test]
fn a_doctype_or_a_truncated_model_description_is_refused_in_one_line() {
    let base = plant2();
    let mut zip = zip::ZipArchive::new(File::open(&base).unwrap_or_else(|e| panic!("{e}")))
        .unwrap_or_else(|e| panic!("{}: {e}", base.display()));
    let mut xml = String::new();
    std::io::Read::read_to_string(
        &mut zip.by_name("modelDescription.xml").unwrap_or_else(|e| panic!("{e}")),
        &mut xml,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let root = xml
        .find("<fmiModelDescription")
        .unwrap_or_else(|| panic!("no root element"));

    let laughs: String = {
        let mut dtd = String::from("<!DOCTYPE fmiModelDescription [\n  <!ENTITY lol0 \"lol\">\n");
        for i in 1..10 {
            let prev = format!("&lol{};", i - 1);
            dtd.push_str(&format!("  <!ENTITY lol{i} \"{}\">\n", prev.repeat(10)));
        }
        dtd.push_str("]>\n");
        let head = &xml[..root];
        let body = xml[root..].replacen("<fmiModelDescription", "<fmiModelDescription description=\"&lol9;\"", 1);
        format!("{head}{dtd}{body}")
    };
    let lines_before = xml[..root].matches('\n').count() + 1;
    // Cut inside the variable list: well-formed so far, then the end is missing.
    let cut = xml.len() / 2;
    let cut = (0..=cut).rev().find(|&i| xml.is_char_boundary(i)).unwrap_or(0);
    let truncated = &xml[..cut];

    let sandbox = Sandbox::new();
    for (name, text, want) in [
        (
            "laughs.fmu",
            laughs.as_str(),
            format!("line {lines_before}, column 1: a DOCTYPE declaration is refused"),
        ),
        ("truncated.fmu", truncated, "line ".to_owned()),
        (
            "garbage.fmu",
            "<fmiModelDescription fmiVersion=\"2.0\"><<",
            "not well-formed".to_owned(),
        ),
    ] {
        let fmu = sandbox.variant(
            name,
            &base,
            &["modelDescription.xml"],
            add_file("modelDescription.xml", text.as_bytes()),
            none,
        );
        let stderr = sandbox.refused(
            &fmu,
            &[],
            &[&format!("modelDescription.xml in {}: ", fmu.display()), &want],
        );
        if name == "truncated.fmu" {
            assert!(
                stderr.contains("the file ends inside") || stderr.contains("not well-formed"),
                "{stderr}"
            );
        }
    }
}

#!/usr/bin/env python3
"""Checks the binaries inside FMUs: right machine, only system libraries, every FMI function.

    tests/platforms/check_binaries.py [--platform FOLDER]... [--library FOLDER=FILE]... [FILE.fmu]...

For every `binaries/<folder>/<modelIdentifier>.<ext>` of each FMU (the folders given
with --platform must be there), and every bare library given
with --library as if it were in binaries/FOLDER of an FMI 2.0 FMU (a cargo output that no
FMU carries yet, such as the AArch64 one before FMI 3.0 packaging):

- the file is a PE (Windows), ELF (Linux) or Mach-O (macOS) library for the folder's
  machine (x86-64, AArch64/arm64), and an arm64 Mach-O carries an ad-hoc (or other) code
  signature, without which Apple Silicon does not load it;
- it imports only libraries every installation of that OS has: on Windows KERNEL32,
  ntdll, msvcrt (the system C runtime, not a Visual C++ redistributable), the API sets
  api-ms-win-*, and what Rust's std links, bcryptprimitives (ProcessPrng, Windows 10
  and later), USERENV, WS2_32, ADVAPI32; so no libgcc_s*, libwinpthread*, libstdc++*,
  vcruntime*/msvcp*. On Linux the glibc family (libc, libm, libpthread, libdl, librt,
  the dynamic loader) and libgcc_s; on macOS /usr/lib and /System/Library only;
- it exports every FMI function: the 34 of FMI 2.0 Co-Simulation in an FMI 2.0 FMU, the
  common and Co-Simulation functions of FMI 3.0 in an FMI 3.0 FMU, and those of Model
  Exchange too where the description offers it; and every binary of one FMU exports the
  same `fmi*` names.

Prints one line per binary (with the newest glibc symbol version an ELF file needs, the
signature of a Mach-O file) and
exits 0, or prints one line per problem and exits 1. Bad usage, an unreadable FMU or a
missing tool: one line, exit 2. Needs readelf and an objdump that reads PE
(x86_64-w64-mingw32-objdump, or binutils' objdump); Mach-O files are read here.
"""

import io
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

FMI2_FUNCTIONS = """
fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate
fmi2Reset fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal
fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2GetFMUstate fmi2SetFMUstate
fmi2FreeFMUstate fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives
fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus
fmi2GetBooleanStatus fmi2GetStringStatus
""".split()

# FMI 3.0: the functions of every interface type, and those of Co-Simulation.
FMI3_FUNCTIONS = """
fmi3GetVersion fmi3SetDebugLogging fmi3InstantiateCoSimulation fmi3FreeInstance
fmi3EnterInitializationMode fmi3ExitInitializationMode fmi3EnterEventMode fmi3Terminate
fmi3Reset fmi3GetFloat32 fmi3GetFloat64 fmi3GetInt8 fmi3GetUInt8 fmi3GetInt16
fmi3GetUInt16 fmi3GetInt32 fmi3GetUInt32 fmi3GetInt64 fmi3GetUInt64 fmi3GetBoolean
fmi3GetString fmi3GetBinary fmi3GetClock fmi3SetFloat32 fmi3SetFloat64 fmi3SetInt8
fmi3SetUInt8 fmi3SetInt16 fmi3SetUInt16 fmi3SetInt32 fmi3SetUInt32 fmi3SetInt64
fmi3SetUInt64 fmi3SetBoolean fmi3SetString fmi3SetBinary fmi3SetClock
fmi3GetNumberOfVariableDependencies fmi3GetVariableDependencies fmi3GetFMUState
fmi3SetFMUState fmi3FreeFMUState fmi3SerializedFMUStateSize fmi3SerializeFMUState
fmi3DeserializeFMUState fmi3GetDirectionalDerivative fmi3GetAdjointDerivative
fmi3EnterConfigurationMode fmi3ExitConfigurationMode fmi3GetIntervalDecimal
fmi3GetIntervalFraction fmi3GetShiftDecimal fmi3GetShiftFraction fmi3SetIntervalDecimal
fmi3SetIntervalFraction fmi3SetShiftDecimal fmi3SetShiftFraction
fmi3EvaluateDiscreteStates fmi3UpdateDiscreteStates fmi3EnterStepMode
fmi3GetOutputDerivatives fmi3DoStep
""".split()

# Model Exchange, required where the description offers it.
FMI2_ME_FUNCTIONS = """
fmi2EnterEventMode fmi2NewDiscreteStates fmi2EnterContinuousTimeMode fmi2CompletedIntegratorStep
fmi2SetTime fmi2SetContinuousStates fmi2GetDerivatives fmi2GetEventIndicators
fmi2GetContinuousStates fmi2GetNominalsOfContinuousStates
""".split()
FMI3_ME_FUNCTIONS = """
fmi3InstantiateModelExchange fmi3EnterContinuousTimeMode fmi3CompletedIntegratorStep fmi3SetTime
fmi3SetContinuousStates fmi3GetContinuousStateDerivatives fmi3GetEventIndicators
fmi3GetContinuousStates fmi3GetNominalsOfContinuousStates fmi3GetNumberOfEventIndicators
fmi3GetNumberOfContinuousStates
""".split()


def offers_model_exchange(fmu) -> bool:
    """Whether the FMU's modelDescription.xml has a ModelExchange element."""
    import xml.etree.ElementTree as ET

    try:
        return ET.fromstring(fmu.read("modelDescription.xml")).find("ModelExchange") is not None
    except (KeyError, ET.ParseError):
        return False


WINDOWS_SYSTEM = {
    "kernel32.dll",
    "ntdll.dll",
    "msvcrt.dll",
    "bcryptprimitives.dll",
    "userenv.dll",
    "ws2_32.dll",
    "advapi32.dll",
}
LINUX_SYSTEM = re.compile(
    r"^(libc\.so\.6|libm\.so\.6|libpthread\.so\.0|libdl\.so\.2|librt\.so\.1|libgcc_s\.so\.1"
    r"|ld-linux-x86-64\.so\.2|ld-linux-aarch64\.so\.1)$"
)

# folder -> (format, machine as the tools name it)
FOLDERS = {
    "win64": ("pe", "x86-64"),
    "x86_64-windows": ("pe", "x86-64"),
    "linux64": ("elf", "X86-64"),
    "x86_64-linux": ("elf", "X86-64"),
    "aarch64-linux": ("elf", "AArch64"),
    "darwin64": ("macho", "x86-64"),
    "x86_64-darwin": ("macho", "x86-64"),
    "aarch64-darwin": ("macho", "arm64"),
}
# What every macOS has: libSystem and the rest of /usr/lib, and the system frameworks (no
# @rpath, Homebrew or /usr/local).
MACOS_SYSTEM = re.compile(r"^(/usr/lib/|/System/Library/)")


class Usage(Exception):
    pass


def tool(*names):
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    raise Usage(f"none of {', '.join(names)} is installed (apt-get install binutils binutils-mingw-w64-x86-64)")


def output(*command):
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise Usage(f"`{' '.join(command)}` failed: {result.stderr.strip()}")
    return result.stdout


def pe_facts(path):
    objdump = tool("x86_64-w64-mingw32-objdump", "objdump")
    header = output(objdump, "-f", str(path))
    machine = "x86-64" if "file format pei-x86-64" in header else "not x86-64 PE"
    private = output(objdump, "-p", str(path))
    imports = re.findall(r"DLL Name: (\S+)", private)
    table = private.split("[Ordinal/Name Pointer] Table", 1)
    exports = set(re.findall(r"^\s*\[\s*\d+\]\s+(\S+)\s*$", table[1], re.M)) if len(table) == 2 else set()
    return machine, imports, exports, None


def elf_facts(path):
    readelf = tool("readelf")
    header = output(readelf, "-h", str(path))
    match = re.search(r"Machine:\s+(.*)", header)
    machine_text = match.group(1) if match else ""
    machine = "AArch64" if "AArch64" in machine_text else "X86-64" if "X86-64" in machine_text else machine_text
    dynamic = output(readelf, "-d", "-W", str(path))
    needed = re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dynamic)
    symbols = output(readelf, "--dyn-syms", "-W", str(path))
    exports = set()
    glibc = []
    for line in symbols.splitlines():
        fields = line.split()
        if len(fields) >= 8 and fields[3] == "FUNC" and fields[4] == "GLOBAL" and fields[6] != "UND":
            exports.add(fields[7].split("@")[0])
        glibc += [tuple(int(p) for p in v.split(".")) for v in re.findall(r"@GLIBC_(\d+(?:\.\d+)+)", line)]
    newest = ".".join(map(str, max(glibc))) if glibc else None
    return machine, needed, exports, newest


def uleb(data, i):
    value = shift = 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def export_trie(data, start, size):
    """The names in a Mach-O export trie (LC_DYLD_EXPORTS_TRIE or LC_DYLD_INFO's)."""
    trie, names, pending = data[start:start + size], set(), [(0, b"")]
    while pending:
        node, prefix = pending.pop()
        terminal, i = uleb(trie, node)
        if terminal:
            names.add(prefix.decode("utf-8", "replace"))
        i += terminal
        count, i = trie[i], i + 1
        for _ in range(count):
            end = trie.index(b"\0", i)
            edge = trie[i:end]
            child, i = uleb(trie, end + 1)
            pending.append((child, prefix + edge))
    return names


def macho_facts(path):
    """Machine, linked dylibs, exported names and whether it carries an ad-hoc signature,
    read from the 64-bit Mach-O file itself (no tool on Linux reads all of it)."""
    import struct

    data = path.read_bytes()
    if len(data) < 32 or struct.unpack_from("<I", data, 0)[0] != 0xFEEDFACF:
        return "not a 64-bit Mach-O", [], set(), None
    cpu, _, filetype, ncmds = struct.unpack_from("<iiII", data, 4)
    machine = {0x01000007: "x86-64", 0x0100000C: "arm64"}.get(cpu, hex(cpu))
    if filetype != 6:
        machine += " (not a dylib)"
    dylibs, exports, signature, offset = [], set(), "no code", 32
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, offset)
        if cmd in (0xC, 0x80000018, 0x8000001F):  # LC_LOAD_DYLIB, _WEAK_, LC_REEXPORT_DYLIB
            name_at = struct.unpack_from("<I", data, offset + 8)[0]
            dylibs.append(data[offset + name_at:offset + size].split(b"\0")[0].decode())
        elif cmd == 0x80000033:  # LC_DYLD_EXPORTS_TRIE
            exports |= export_trie(data, *struct.unpack_from("<II", data, offset + 8))
        elif cmd in (0x22, 0x80000022):  # LC_DYLD_INFO(_ONLY): export trie at +40
            exports |= export_trie(data, *struct.unpack_from("<II", data, offset + 40))
        elif cmd == 0x1D:  # LC_CODE_SIGNATURE: a SuperBlob holding the CodeDirectory
            blob_at = struct.unpack_from("<I", data, offset + 8)[0]
            magic, _, count = struct.unpack_from(">III", data, blob_at)
            for k in range(count if magic == 0xFADE0CC0 else 0):
                _, at = struct.unpack_from(">II", data, blob_at + 12 + 8 * k)
                if struct.unpack_from(">I", data, blob_at + at)[0] == 0xFADE0C02:
                    flags = struct.unpack_from(">I", data, blob_at + at + 12)[0]
                    signature = "ad-hoc" if flags & 0x2 else "a non-ad-hoc"
        offset += size
    # C names carry a leading underscore in Mach-O.
    return machine, dylibs, {e[1:] for e in exports if e.startswith("_")}, signature


def fmi_version(fmu):
    text = fmu.read("modelDescription.xml").decode("utf-8", "replace")
    match = re.search(r"<fmiModelDescription\b[^>]*\bfmiVersion=\"([^\"]+)\"", text)
    if not match:
        raise Usage("modelDescription.xml has no fmiVersion")
    return match.group(1)


def check_library(folder, path, problems):
    """A bare library: what check_fmu checks of one binary, against the FMI 2.0 functions."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise Usage(f"cannot read {path}: {e.strerror}") from None
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as fmu:
        fmu.writestr("modelDescription.xml", '<fmiModelDescription fmiVersion="2.0"/>')
        fmu.writestr(f"binaries/{folder}/{Path(path).name}", data)
    check_fmu(path, [folder], problems, zipfile.ZipFile(buffer))


def check_fmu(path, platforms, problems, fmu=None):
    try:
        fmu = fmu or zipfile.ZipFile(path)
        version = fmi_version(fmu)
    except (OSError, zipfile.BadZipFile, KeyError) as e:
        raise Usage(f"cannot read {path}: {e}") from None
    required = FMI2_FUNCTIONS if version.startswith("2.") else FMI3_FUNCTIONS
    if offers_model_exchange(fmu):
        required = required + (FMI2_ME_FUNCTIONS if version.startswith("2.") else FMI3_ME_FUNCTIONS)
    binaries = {}
    for name in fmu.namelist():
        parts = name.split("/")
        if len(parts) == 3 and parts[0] == "binaries" and parts[2]:
            binaries[parts[1]] = name
    for folder in platforms:
        if folder not in binaries:
            problems.append(f"{path}: no binaries/{folder}/ (has {', '.join(sorted(binaries)) or 'none'})")
    chosen = binaries
    exported = {}
    with tempfile.TemporaryDirectory() as tmp:
        for folder, name in sorted(chosen.items()):
            where = f"{path}:{name}" if path.endswith(".fmu") else f"{path} as {name}"
            if folder not in FOLDERS:
                problems.append(f"{where}: unknown platform folder {folder}")
                continue
            kind, machine = FOLDERS[folder]
            library = Path(tmp) / folder / Path(name).name
            library.parent.mkdir()
            library.write_bytes(fmu.read(name))
            facts = {"pe": pe_facts, "elf": elf_facts, "macho": macho_facts}[kind]
            found, imports, exports, extra = facts(library)
            if found != machine:
                problems.append(f"{where}: machine {found}, expected {machine}")
            if kind == "pe":
                foreign = [d for d in imports if d.lower() not in WINDOWS_SYSTEM and not d.lower().startswith("api-ms-win-")]
            elif kind == "elf":
                foreign = [d for d in imports if not LINUX_SYSTEM.match(d)]
            else:
                foreign = [d for d in imports if not MACOS_SYSTEM.match(d)]
                # Apple Silicon refuses to load unsigned code; the linker's ad-hoc signature
                # is enough.
                if machine == "arm64" and extra == "no code":
                    problems.append(f"{where}: no code signature: arm64 macOS loads only signed code (ad-hoc suffices)")
            if foreign:
                problems.append(f"{where}: imports non-system libraries: {', '.join(foreign)}")
            missing = [f for f in required if f not in exports]
            if missing:
                problems.append(f"{where}: does not export {len(missing)} FMI {version} functions: {', '.join(missing[:8])}")
            exported[folder] = {e for e in exports if e.startswith("fmi")}
            note = "" if not extra else f", {extra} signature" if kind == "macho" else f", needs glibc {extra}"
            print(
                f"check_binaries: {where}: {found}, imports {', '.join(sorted(set(imports), key=str.lower))}; "
                f"{len(exported[folder])} fmi* exports{note}"
            )
    if len({frozenset(e) for e in exported.values()}) > 1:
        problems.append(f"{path}: the platforms export different fmi* functions: "
                        + "; ".join(f"{f}: {len(e)}" for f, e in sorted(exported.items())))


def main(argv):
    usage = "usage: check_binaries.py [--platform FOLDER]... [--library FOLDER=FILE]... [FILE.fmu]..."
    platforms, libraries, fmus = [], [], []
    args = iter(argv[1:])
    for arg in args:
        if arg == "--platform":
            folder = next(args, None)
            if folder not in FOLDERS:
                print(f"check_binaries: --platform needs one of {', '.join(FOLDERS)}", file=sys.stderr)
                return 2
            platforms.append(folder)
        elif arg == "--library":
            folder, _, file = (next(args, None) or "").partition("=")
            if folder not in FOLDERS or not file:
                print(f"check_binaries: --library needs FOLDER=FILE, FOLDER one of {', '.join(FOLDERS)}",
                      file=sys.stderr)
                return 2
            libraries.append((folder, file))
        elif arg.startswith("-"):
            print(f"check_binaries: unknown option {arg} ({usage})", file=sys.stderr)
            return 2
        else:
            fmus.append(arg)
    if not fmus and not libraries:
        print(usage, file=sys.stderr)
        return 2
    problems = []
    try:
        for fmu in fmus:
            check_fmu(fmu, platforms, problems)
        for folder, file in libraries:
            check_library(folder, file, problems)
    except Usage as e:
        print(f"check_binaries: {e}", file=sys.stderr)
        return 2
    for p in problems:
        print(f"check_binaries: FAIL: {p}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

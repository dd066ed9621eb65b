#!/usr/bin/env python3
"""Checks the binaries inside FMUs: right machine, only system libraries, every FMI function.

    tests/platforms/check_binaries.py [--platform FOLDER]... [--library FOLDER=FILE]... [FILE.fmu]...

For every `binaries/<folder>/<modelIdentifier>.<ext>` of each FMU (or only the folders
given with --platform, each of which must then be there), and every bare library given
with --library as if it were in binaries/FOLDER of an FMI 2.0 FMU (a cargo output that no
FMU carries yet, such as the AArch64 one before FMI 3.0 packaging):

- the file is a PE (Windows) or ELF (Linux) library for the folder's machine (x86-64 or
  AArch64);
- it imports only libraries every installation of that OS has: on Windows KERNEL32,
  ntdll, msvcrt (the system C runtime, not a Visual C++ redistributable), the API sets
  api-ms-win-*, and what Rust's std links, bcryptprimitives (ProcessPrng, Windows 10
  and later), USERENV, WS2_32, ADVAPI32; so no libgcc_s*, libwinpthread*, libstdc++*,
  vcruntime*/msvcp*. On Linux the glibc family (libc, libm, libpthread, libdl, librt,
  the dynamic loader) and libgcc_s;
- it exports every FMI function: the 34 of FMI 2.0 Co-Simulation in an FMI 2.0 FMU, the
  common and Co-Simulation functions of FMI 3.0 in an FMI 3.0 FMU, and every binary of
  one FMU exports the same `fmi*` names.

Prints one line per binary (with the newest glibc symbol version an ELF file needs) and
exits 0, or prints one line per problem and exits 1. Bad usage, an unreadable FMU or a
missing tool: one line, exit 2. Needs readelf and an objdump that reads PE
(x86_64-w64-mingw32-objdump, or binutils' objdump).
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
}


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
    binaries = {}
    for name in fmu.namelist():
        parts = name.split("/")
        if len(parts) == 3 and parts[0] == "binaries" and parts[2]:
            binaries[parts[1]] = name
    for folder in platforms:
        if folder not in binaries:
            problems.append(f"{path}: no binaries/{folder}/ (has {', '.join(sorted(binaries)) or 'none'})")
    chosen = {f: n for f, n in binaries.items() if not platforms or f in platforms}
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
            found, imports, exports, glibc = (pe_facts if kind == "pe" else elf_facts)(library)
            if found != machine:
                problems.append(f"{where}: machine {found}, expected {machine}")
            if kind == "pe":
                foreign = [d for d in imports if d.lower() not in WINDOWS_SYSTEM and not d.lower().startswith("api-ms-win-")]
            else:
                foreign = [d for d in imports if not LINUX_SYSTEM.match(d)]
            if foreign:
                problems.append(f"{where}: imports non-system libraries: {', '.join(foreign)}")
            missing = [f for f in required if f not in exports]
            if missing:
                problems.append(f"{where}: does not export {len(missing)} FMI {version} functions: {', '.join(missing[:8])}")
            exported[folder] = {e for e in exports if e.startswith("fmi")}
            note = f", needs glibc {glibc}" if glibc else ""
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

"""Build and package the benchmark's trivial FMUs into target/bench-fmus/.

    .venv/bin/python bench/package_trivial_fmus.py

TrivialPlant and TrivialController (bench/trivial-plant, bench/trivial-controller)
have the real FMUs' connected ports on the project's own FMI runtime and no physics.
They are built with the `fmu` cargo profile, the one the shipped FMUs use, so that
the fmpy overhead benchmark compares like with like. The archive layout is the one
`packaging` writes: modelDescription.xml (and documentation/) from each crate's
describe binary, plus binaries/<platform>/<modelIdentifier>.<ext>.
"""

from __future__ import annotations

import argparse
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PROFILE = "fmu"


@dataclass(frozen=True)
class TrivialFmu:
    crate: str
    model_identifier: str


FMUS = (TrivialFmu("trivial-plant", "TrivialPlant"), TrivialFmu("trivial-controller", "TrivialController"))


def _platform() -> tuple[str, str, str]:
    """FMI platform folder, library prefix and extension of this host."""
    system = platform.system()
    if system == "Linux":
        return "linux64", "lib", "so"
    if system == "Darwin":
        return "darwin64", "lib", "dylib"
    if system == "Windows":
        return "win64", "", "dll"
    raise SystemExit(f"package_trivial_fmus: unsupported platform {system}")


def build() -> None:
    cmd = ["cargo", "build", "--quiet", "--profile", PROFILE]
    for fmu in FMUS:
        cmd += ["-p", fmu.crate]
    subprocess.run(cmd, cwd=REPO, check=True)


def package(fmu: TrivialFmu, target: Path, out: Path) -> Path:
    folder, prefix, ext = _platform()
    exe = ".exe" if platform.system() == "Windows" else ""
    with tempfile.TemporaryDirectory(prefix=f"{fmu.model_identifier}-") as tmp:
        staging = Path(tmp)
        describe = target / PROFILE / f"{fmu.model_identifier}-describe{exe}"
        subprocess.run([str(describe), str(staging)], check=True)
        library = target / PROFILE / f"{prefix}{fmu.crate.replace('-', '_')}.{ext}"
        binaries = staging / "binaries" / folder
        binaries.mkdir(parents=True)
        shutil.copy2(library, binaries / f"{fmu.model_identifier}.{ext}")
        archive = out / f"{fmu.model_identifier}.fmu"
        with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(staging.rglob("*")):
                if path.is_file():
                    # FMI archives use '/' whatever the host's separator.
                    zf.write(path, path.relative_to(staging).as_posix())
    return archive


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "target" / "bench-fmus",
                        help="output folder (default: %(default)s)")
    parser.add_argument("--no-build", action="store_true", help="package what target/fmu already holds")
    args = parser.parse_args(argv)
    target = REPO / "target"
    try:
        if not args.no_build:
            build()
        args.out.mkdir(parents=True, exist_ok=True)
        for fmu in FMUS:
            print(f"wrote {package(fmu, target, args.out)}")
    except (subprocess.CalledProcessError, OSError) as exc:
        print(f"package_trivial_fmus: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

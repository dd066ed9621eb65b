#!/usr/bin/env python3
"""Writes a test-only copy of an FMI 2.0 FMU whose only binary is another library.

    tests/platforms/retarget_fmu.py SOURCE.fmu LIBRARY.so OUT.fmu

FMI 2.0 has no platform folder for AArch64 Linux, so dist/*.fmu carry no AArch64
binary. FMI 2.0 importers on that platform (FMPy, rust-fmi's `fmi` crate, which
cosim-run uses) look in binaries/linux64/ by convention; this puts LIBRARY there, so the
AArch64 build of cosim-run can run the shipped model descriptions against the AArch64
library under QEMU. Never shipped: tests/platforms/aarch64.sh writes it under target/.
Bad usage or input: one line, exit 2.
"""

import sys
import zipfile


def main(argv):
    if len(argv) != 4:
        print("usage: retarget_fmu.py SOURCE.fmu LIBRARY.so OUT.fmu", file=sys.stderr)
        return 2
    source, library, out = argv[1:]
    try:
        with zipfile.ZipFile(source) as src, open(library, "rb") as lib:
            names = src.namelist()
            binaries = [n for n in names if n.startswith("binaries/linux64/") and n.endswith(".so")]
            if len(binaries) != 1:
                print(f"retarget_fmu: {source} has {len(binaries)} binaries/linux64/*.so, expected 1", file=sys.stderr)
                return 2
            with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
                for name in names:
                    if not name.startswith("binaries/"):
                        dst.writestr(src.getinfo(name), src.read(name))
                dst.writestr(binaries[0], lib.read())
    except (OSError, zipfile.BadZipFile) as e:
        print(f"retarget_fmu: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

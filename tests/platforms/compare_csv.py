#!/usr/bin/env python3
"""Compares two cosim-run CSV files value by value at full precision.

    tests/platforms/compare_csv.py REFERENCE.csv OTHER.csv

Exit 0 if both have the same columns and every value is bit for bit the same (the
runner prints shortest round-trip decimals, so equal text is equal bits; the files are
also compared as floats so that a formatting difference alone would be reported as
such). Otherwise one summary line (how many columns differ, the largest absolute and
relative difference, where the first difference is), a line per differing column
(at most 10), and exit 1. Bad usage or unreadable input: one line, exit 2.
"""

import csv
import math
import struct
import sys


def read(path):
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise SystemExit(f"compare_csv: cannot read {path}: {e.strerror}") from None
    if not rows:
        raise SystemExit(f"compare_csv: {path} is empty")
    header, body = rows[0], rows[1:]
    try:
        columns = [[float(row[i]) for row in body] for i in range(len(header))]
    except (ValueError, IndexError):
        raise SystemExit(f"compare_csv: {path} is not a rectangular table of numbers") from None
    return header, columns, body


def bits(x):
    return struct.pack("<d", x)


def main(argv):
    if len(argv) != 3:
        print("usage: compare_csv.py REFERENCE.csv OTHER.csv", file=sys.stderr)
        return 2
    try:
        with open(argv[1], "rb") as a, open(argv[2], "rb") as b:
            # The common case, without parsing 1.7 million numbers twice.
            data = a.read()
            if data == b.read():
                print(f"compare_csv: identical: the same {len(data)} bytes, every value bit for bit")
                return 0
    except OSError as e:
        print(f"compare_csv: cannot read {e.filename}: {e.strerror}", file=sys.stderr)
        return 2
    try:
        ref_header, ref, ref_text = read(argv[1])
        other_header, other, other_text = read(argv[2])
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    if ref_header != other_header or len(ref[0]) != len(other[0]):
        print(
            f"compare_csv: different tables: {len(ref_header)} columns x {len(ref[0])} rows "
            f"against {len(other_header)} x {len(other[0])}"
        )
        return 1
    time = ref[0]
    differing = []
    max_abs = max_rel = 0.0
    for name, a, b in zip(ref_header, ref, other):
        first = None
        col_abs = col_rel = 0.0
        for k, (x, y) in enumerate(zip(a, b)):
            if bits(x) == bits(y):
                continue
            if first is None:
                first = k
            d = abs(x - y) if math.isfinite(x) and math.isfinite(y) else math.inf
            col_abs = max(col_abs, d)
            scale = max(abs(x), abs(y))
            col_rel = max(col_rel, d / scale if scale > 0 else math.inf)
        if first is not None:
            differing.append((name, first, col_abs, col_rel))
            max_abs, max_rel = max(max_abs, col_abs), max(max_rel, col_rel)
    rows = len(time)
    if not differing:
        text_same = ref_text == other_text
        note = "" if text_same else " (the values are equal but their text differs)"
        print(f"compare_csv: identical: {len(ref_header)} columns x {rows} rows bit for bit{note}")
        return 0 if text_same else 1
    earliest = min(differing, key=lambda d: d[1])
    print(
        f"compare_csv: {len(differing)} of {len(ref_header)} columns differ; max |diff| {max_abs:.3e}, "
        f"max relative {max_rel:.3e}; first at t = {time[earliest[1]]!r} in {earliest[0]}"
    )
    for name, first, col_abs, col_rel in sorted(differing, key=lambda d: d[1])[:10]:
        print(f"  {name}: from t = {time[first]!r}, max |diff| {col_abs:.3e}, relative {col_rel:.3e}")
    return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))

#!/usr/bin/env python3
"""Loads CSV files written by imucal with the readers of other tools, without options.

Usage: check_csv.py SPEC
SPEC has one line per file: PATH<TAB>COLUMNS (comma separated)<TAB>ROWS.

Each file is read with csv.DictReader (always: the standard library), numpy.genfromtxt(names=True,
delimiter=',') and pandas.read_csv when they are installed (Debian: python3-numpy, python3-pandas),
and each reader must give exactly the expected column names and number of data rows. With
octave-cli on PATH (Debian: octave), the files of numbers only (no text column) are also read with
Octave's importdata(FILE) (column names and rows) and csvread(FILE) (without options: the header
becomes a first row of zeros, so rows + 1 rows). Prints one
line per file and reader, then 'readers: ...' naming the readers used and those missing. Exit 0
when every check passed, 1 otherwise.
"""
import csv
import os
import shutil
import subprocess
import sys
import tempfile

failures = []


def check(path, what, names, rows, want_names, want_rows):
    if list(names) != want_names:
        failures.append(f"{path}: {what}: columns {list(names)}, expected {want_names}")
    elif rows != want_rows:
        failures.append(f"{path}: {what}: {rows} rows, expected {want_rows}")
    else:
        print(f"ok {what}: {path}: {len(want_names)} columns, {rows} rows")


TEXT_COLUMNS = {"sensor", "state", "cause", "reason"}


def checkOctave(octave, spec):
    """One Octave run for all numeric files: prints 'PATH|names|rows|csvread rows' per file."""
    numeric = [(p, c, r) for p, c, r in spec if not TEXT_COLUMNS.intersection(c)]
    if not numeric:
        return
    lines = []
    for i, (p, _, _) in enumerate(numeric):
        q = p.replace("'", "''")
        lines.append(f"s = importdata('{q}'); a = csvread('{q}'); "
                     f"printf('%d|%s|%d|%d|%d\\n', {i}, strjoin(s.colheaders, ','), rows(s.data), columns(s.data), rows(a));")
    with tempfile.NamedTemporaryFile("w", suffix=".m", delete=False) as f:
        f.write("\n".join(lines) + "\n")
        script = f.name
    try:
        out = subprocess.run([octave, "--no-gui", "--quiet", "--no-window-system", script],
                             capture_output=True, text=True, timeout=300)
    finally:
        os.unlink(script)
    seen = set()
    for line in out.stdout.splitlines():
        parts = line.split("|")
        if len(parts) != 5 or not parts[0].isdigit():
            continue
        i = int(parts[0])
        path, want_names, want_rows = numeric[i]
        seen.add(i)
        check(path, "octave importdata", parts[1].split(","), int(parts[2]), want_names, want_rows)
        if int(parts[3]) != len(want_names):
            failures.append(f"{path}: octave importdata: {parts[3]} data columns, expected {len(want_names)}")
        # csvread without options reads the header line as a row of zeros.
        check(path, "octave csvread (header as a row of zeros)", want_names, int(parts[4]) - 1, want_names, want_rows)
    for i, (path, _, _) in enumerate(numeric):
        if i not in seen:
            failures.append(f"{path}: octave read nothing: {out.stderr.strip()[:400]}")


def main():
    spec = []
    with open(sys.argv[1], encoding="utf-8") as f:
        for line in f:
            if line.strip():
                path, cols, rows = line.rstrip("\n").split("\t")
                spec.append((path, cols.split(","), int(rows)))
    try:
        import numpy
    except ImportError:
        numpy = None
    try:
        import pandas
    except ImportError:
        pandas = None
    for path, want_names, want_rows in spec:
        with open(path, newline="", encoding="utf-8") as f:
            r = csv.DictReader(f)
            rows = list(r)
            check(path, "csv.DictReader", r.fieldnames or [], len(rows), want_names, want_rows)
        if numpy is not None:
            # dtype=None: text columns (the trace's sensor and state) stay text, empty fields NaN.
            a = numpy.genfromtxt(path, names=True, delimiter=",", dtype=None, encoding="utf-8")
            a = numpy.atleast_1d(a)
            check(path, "numpy.genfromtxt", a.dtype.names or [], a.shape[0], want_names, want_rows)
        if pandas is not None:
            d = pandas.read_csv(path)
            check(path, "pandas.read_csv", list(d.columns), len(d), want_names, want_rows)
    octave = shutil.which("octave-cli")
    if octave is not None:
        checkOctave(octave, spec)
    used = ["csv.DictReader"] + (["numpy.genfromtxt"] if numpy else []) + (["pandas.read_csv"] if pandas else [])
    missing = ([] if numpy else ["numpy (apt-get install python3-numpy)"]) + \
              ([] if pandas else ["pandas (apt-get install python3-pandas)"]) + \
              ([] if octave else ["octave-cli (apt-get install octave)"])
    if octave:
        used.append("octave importdata and csvread")
    print("readers: " + ", ".join(used) + ("; not installed, skipped: " + ", ".join(missing) if missing else ""))
    for f in failures:
        print("FAIL " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

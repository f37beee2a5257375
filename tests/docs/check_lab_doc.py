#!/usr/bin/env python3
"""Run every command of docs/lab.md and check it (issue 20: the student's walk through the lab).

The doc's console blocks (```console ... ```) hold commands, each a line starting with "$ ",
followed by their output. This script takes, in order, every command that starts with
"$ imucal ", "$ R=" or "$ mkdir " (a line ending in a backslash continues on the next line),
runs them one after the other in one bash shell, in a temporary folder laid out as the
repository is (work/ is the working directory, ../shared/data/real a link to the recordings),
with the built imucal first on PATH and CYCLONEDDS_URI unset, and checks

  - the exit code: 0, or the code of a trailing comment "# exits N" on the command;
  - the output: every line the doc shows under a command (up to the next command or the end of
    the block) must be a line of what the command printed (stdout and stderr together), except
    lines holding "…" (trimmed output) and blank lines. So the doc's numbers are the real ones.

docs/lab.md is written from tests/docs/lab.md.in by update_lab_doc.py (same layout and PATH).

Usage: check_lab_doc.py DOC IMUCAL_BIN_DIR REAL_DATA_DIR [--keep DIR]
Exit 0: all passed; 1: a command failed (named with its doc line); 77: the recordings are absent
(ctest SKIP_RETURN_CODE).
"""
import os
import re
import shutil
import shlex
import subprocess
import sys
import tempfile
import time

SKIP = 77
RUN_PREFIXES = ("imucal ", "R=", "mkdir ")
EXITS = re.compile(r"\s+#\s*exits\s+(\d+)\s*$")


def parse(doc_path):
    """[(doc line number, command text, expected exit code, [expected output lines])]"""
    with open(doc_path, encoding="utf-8") as f:
        lines = f.read().split("\n")
    commands = []
    in_block = False
    current = None
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            if not in_block:
                in_block = True  # an opening fence, any info string
            elif line.strip() == "```":
                in_block = False
                current = None
            i += 1
            continue
        if not in_block:
            i += 1
            continue
        if line.startswith("$ "):
            number = i + 1
            text = line[2:]
            while text.endswith("\\") and i + 1 < len(lines):
                i += 1
                text = text[:-1].rstrip() + " " + lines[i].strip()
            current = None
            if text.startswith(RUN_PREFIXES):
                expected = 0
                m = EXITS.search(text)
                if m:
                    expected = int(m.group(1))
                    text = text[: m.start()]
                current = (number, text.strip(), expected, [])
                commands.append(current)
        elif current is not None:
            shown = line.rstrip()
            if shown and "…" not in shown:
                current[3].append(shown)
        i += 1
    return commands


def main():
    args = sys.argv[1:]
    keep = None
    if "--keep" in args:
        k = args.index("--keep")
        keep = args[k + 1]
        del args[k : k + 2]
    if len(args) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    doc, bin_dir, real = (os.path.abspath(a) for a in args)
    if not os.path.isdir(real):
        print(f"SKIP: the recordings {real} are absent (docs/lab.md runs on them)")
        return SKIP
    imucal = os.path.join(bin_dir, "imucal")
    if not os.access(imucal, os.X_OK):
        print(f"FAIL: no executable {imucal}")
        return 1
    commands = parse(doc)
    if not any(c[1].startswith("imucal ") for c in commands):
        print(f"FAIL: {doc}: no '$ imucal ' command in a console block")
        return 1

    root = keep or tempfile.mkdtemp(prefix="imucal-labdoc-")
    work = os.path.join(root, "work")
    os.makedirs(work, exist_ok=True)
    shared = os.path.join(root, "shared", "data")
    os.makedirs(shared, exist_ok=True)
    link = os.path.join(shared, "real")
    if not os.path.exists(link):
        os.symlink(real, link)

    env = dict(os.environ)
    env.pop("CYCLONEDDS_URI", None)
    env["PATH"] = bin_dir + os.pathsep + env.get("PATH", "")
    env["LC_ALL"] = "C.UTF-8"

    # One shell for all, so that R=... carries over; each command's output to its own file and
    # its exit code after a marker line.
    script = ["cd " + shlex.quote(work)]
    for n, (line, text, expected, _) in enumerate(commands):
        out = os.path.join(root, f"cmd{n}.out")
        script.append(f"( {text} ) > {shlex.quote(out)} 2>&1; echo \"rc {n} $?\"")
        if text.startswith("R="):  # a variable for the commands after it
            script.append(text)
    start = time.monotonic()
    proc = subprocess.run(["bash", "-c", "\n".join(script)], env=env, capture_output=True,
                          text=True, timeout=600)
    took = time.monotonic() - start
    codes = {}
    for l in proc.stdout.splitlines():
        m = re.fullmatch(r"rc (\d+) (\d+)", l)
        if m:
            codes[int(m.group(1))] = int(m.group(2))

    failures = 0
    for n, (line, text, expected, shown) in enumerate(commands):
        out_path = os.path.join(root, f"cmd{n}.out")
        try:
            with open(out_path, encoding="utf-8", errors="replace") as f:
                output = f.read()
        except OSError:
            output = ""
        got = codes.get(n)
        printed = {l.rstrip() for l in output.split("\n")}
        missing = [s for s in shown if s not in printed]
        if got != expected or missing:
            failures += 1
            print(f"FAIL: {doc}:{line}: $ {text}")
            if got != expected:
                print(f"  exit code {got}, the doc says {expected}"
                      + ("" if expected else " (mark a command meant to fail with '# exits N')"))
            for s in missing[:5]:
                print(f"  the doc shows a line it did not print: {s}")
            if len(missing) > 5:
                print(f"  ... and {len(missing) - 5} more lines")
            print("  its output:")
            for l in output.rstrip("\n").split("\n")[:40]:
                print("    " + l)
    if proc.stderr.strip():
        print(proc.stderr.rstrip())
    print(f"{len(commands)} commands of {doc} run in {took:.1f} s: "
          f"{len(commands) - failures} as documented, {failures} not")
    if failures:
        print(f"(the commands' outputs are kept in {root})")
        return 1
    if keep is None:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

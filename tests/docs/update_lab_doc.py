#!/usr/bin/env python3
"""Write docs/lab.md from its template tests/docs/lab.md.in, with the real output of every command.

The template is the doc without the outputs: in its ``` blocks, '$ cmd' lines (a trailing backslash
continues a command; a trailing '# exits N' marks one meant to fail) may be followed by one line
saying what of the output to show: '%keep 1-8,L3' (output lines 1..8 and the last 3), '%grep REGEX'
(the lines matching it), '%none'; without it the whole output is shown. Dropped runs of lines become
one '…' line. The commands run in order, as check_lab_doc.py runs them (a temporary folder laid out
as the repository, the built imucal first on PATH, CYCLONEDDS_URI unset), stdout and stderr merged
line by line as a terminal shows them. Edit the template, then:

  python3 tests/docs/update_lab_doc.py tests/docs/lab.md.in docs/lab.md build/bin ../shared/data/real

and check the numbers the prose quotes against the new output (ctest -R LabDoc checks the rest).
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

EXITS = re.compile(r"\s+#\s*exits\s+(\d+)\s*$")


def keep(output, spec):
    n = len(output)
    sel = set()
    for part in spec.split(","):
        part = part.strip()
        if part.startswith("L"):
            sel.update(range(max(0, n - int(part[1:])), n))
        elif "-" in part:
            a, b = part.split("-")
            sel.update(range(int(a) - 1, min(n, int(b))))
        elif part:
            sel.add(int(part) - 1)
    return [o if k in sel else None for k, o in enumerate(output)]


def collapse(marked):
    shown, gap = [], False
    for o in marked:
        if o is not None:
            shown.append(o)
            gap = False
        elif not gap:
            shown.append("…")
            gap = True
    return shown


def main():
    if len(sys.argv) != 5:
        print(__doc__, file=sys.stderr)
        return 2
    tmpl, out_doc, bin_dir, real = sys.argv[1:]
    bin_dir, real = os.path.abspath(bin_dir), os.path.abspath(real)
    root = tempfile.mkdtemp(prefix="imucal-labdoc-update-")
    work = os.path.join(root, "work")
    os.makedirs(work)
    os.makedirs(os.path.join(root, "shared", "data"))
    os.symlink(real, os.path.join(root, "shared", "data", "real"))
    env = dict(os.environ)
    env.pop("CYCLONEDDS_URI", None)
    env["PATH"] = bin_dir + os.pathsep + env["PATH"]
    env["LC_ALL"] = "C.UTF-8"
    lines = open(tmpl, encoding="utf-8").read().split("\n")
    res, in_block, i, bad = [], False, 0, 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            if not in_block:
                in_block = True
            elif line.strip() == "```":
                in_block = False
            res.append(line)
            i += 1
            continue
        if not (in_block and line.startswith("$ ")):
            res.append(line)
            i += 1
            continue
        cmd_lines = [line]
        while cmd_lines[-1].endswith("\\") and i + 1 < len(lines):
            i += 1
            cmd_lines.append(lines[i])
        res.extend(cmd_lines)
        cmd = " ".join(l.rstrip("\\").strip() for l in cmd_lines)[2:]
        spec = None
        if i + 1 < len(lines) and lines[i + 1].startswith("%"):
            i += 1
            spec = lines[i]
        m = re.match(r"(\w+)=(\S+)$", cmd)
        if m:
            env[m.group(1)] = m.group(2)
        else:
            mx = EXITS.search(cmd)
            expected = int(mx.group(1)) if mx else 0
            run = cmd[: mx.start()] if mx else cmd
            p = subprocess.run(["stdbuf", "-oL", "-eL", "bash", "-c", "exec 2>&1; " + run],
                               cwd=work, env=env, capture_output=True, text=True)
            output = p.stdout.rstrip("\n").split("\n") if p.stdout.strip() else []
            if p.returncode != expected:
                bad += 1
                print(f"{tmpl}: exit code {p.returncode} (expected {expected}): $ {cmd}",
                      file=sys.stderr)
                print("\n".join("    " + o for o in output[:20]), file=sys.stderr)
            if spec and spec.startswith("%none"):
                output = []
            elif spec and spec.startswith("%grep"):
                rx = re.compile(spec[6:])
                output = collapse([o if rx.search(o) else None for o in output])
            elif spec and spec.startswith("%keep"):
                output = collapse(keep(output, spec[6:]))
            res.extend(output)
        i += 1
    shutil.rmtree(root, ignore_errors=True)
    if bad:
        print(f"{bad} commands exited otherwise than marked: {out_doc} left as it was")
        return 1
    with open(out_doc, "w", encoding="utf-8") as f:
        f.write("\n".join(res))
    print(f"wrote {out_doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

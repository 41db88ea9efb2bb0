#!/usr/bin/python3
"""Static analysis of the code that runs on the board: cppcheck and clang-tidy.

  cmake/static-analysis.py HOST_BUILD_DIR CROSS_BUILD_DIR

HOST_BUILD_DIR and CROSS_BUILD_DIR are configured build trees (host preset and
`stm32f4` preset) with compile_commands.json. Checks firmware/, control/,
model/ and hal/ with the repository's .clang-tidy (warnings are errors) and
cppcheck with cmake/cppcheck-suppressions.txt; exits non-zero on any finding.

The cross files (hal/stm32f4, firmware/target) are parsed by clang with
--target=arm-none-eabi and arm-none-eabi-gcc's own system include paths, since
clang-tidy cannot read a GCC cross compile database as it is.
"""
import json
import os
import shlex
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DIRS = ("firmware", "control", "model", "hal")
# GCC-only flags that clang rejects.
GCC_ONLY = ("-fcallgraph-info", "-fstack-usage", "-fno-threadsafe-statics")


def ours(path):
    rel = os.path.relpath(path, ROOT)
    return rel.split(os.sep)[0] in DIRS and not rel.startswith("..")


def gcc_system_includes(compiler, flags):
    out = subprocess.run([compiler, *flags, "-xc++", "-E", "-v", os.devnull],
                         capture_output=True, text=True, check=True).stderr
    lines = out.splitlines()
    start = lines.index("#include <...> search starts here:") + 1
    end = lines.index("End of search list.")
    return [os.path.normpath(l.strip()) for l in lines[start:end]]


def cross_database(build_dir, out_dir):
    entries = json.load(open(os.path.join(build_dir, "compile_commands.json")))
    fixed = []
    for e in entries:
        if not ours(e["file"]):
            continue
        args = shlex.split(e["command"]) if "command" in e else e["arguments"]
        compiler, rest = args[0], args[1:]
        arch = [a for a in rest if a.startswith(("-mcpu", "-mthumb", "-mfpu", "-mfloat-abi"))]
        keep = [a for a in rest if not a.startswith(GCC_ONLY)]
        sysinc = []
        for inc in gcc_system_includes(compiler, arch):
            sysinc += ["-isystem", inc]
        fixed.append({"directory": e["directory"], "file": e["file"],
                      "arguments": ["clang++", "--target=arm-none-eabi", *keep, *sysinc,
                                    "-Wno-unknown-warning-option"]})
    path = os.path.join(out_dir, "compile_commands.json")
    json.dump(fixed, open(path, "w"), indent=1)
    return [e["file"] for e in fixed]


def host_files(build_dir):
    entries = json.load(open(os.path.join(build_dir, "compile_commands.json")))
    return sorted({e["file"] for e in entries if ours(e["file"])})


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    host, cross = (os.path.abspath(a) for a in sys.argv[1:])
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        cross_files = cross_database(cross, tmp)
        for db, files in ((host, host_files(host)), (tmp, cross_files)):
            print(f"clang-tidy: {len(files)} files ({db})", flush=True)
            r = subprocess.run(["clang-tidy", "-p", db, "--quiet", *files],
                               capture_output=True, text=True)
            findings = [l for l in r.stdout.splitlines() if ": error:" in l or ": warning:" in l]
            for l in findings:
                print("  " + l)
            if r.returncode != 0 or findings:
                failed = True
                if not findings:
                    print(r.stdout[-4000:], r.stderr[-4000:])
    sources = sorted(set(host_files(host)) | set(cross_files))
    print(f"cppcheck: {len(sources)} files", flush=True)
    includes = []
    for d in ("model", "control", "hal", "firmware", "hal/host", "hal/stm32f4"):
        inc = os.path.join(ROOT, d, "include")
        includes += ["-I", inc if os.path.isdir(inc) else os.path.join(ROOT, d)]
    r = subprocess.run(["cppcheck", "--enable=warning,style,performance,portability", "--std=c++20",
                        "--inline-suppr", "--error-exitcode=1", "--quiet",
                        f"--suppressions-list={ROOT}/cmake/cppcheck-suppressions.txt",
                        "--template={file}:{line}: {severity}: {message} [{id}]", *includes, *sources],
                       capture_output=True, text=True)
    for l in r.stderr.splitlines():
        print("  " + l)
    if r.returncode != 0:
        failed = True
    print("static analysis:", "FINDINGS" if failed else "clean")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

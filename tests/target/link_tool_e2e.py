#!/usr/bin/env python3
"""End to end: the emulator image under QEMU (netduinoplus2), ballwheel-link over TCP.

QEMU's serial0 (USART1) is a TCP server on 127.0.0.1; each ballwheel-link call
is one connection, as a user's would be. Checks (issue 14, item 6):

  hello              the image answers: its name, protocol 3, its parameter count, its clock
                     (QEMU's 16 MHz HSI), arming waived (an emulator image)
  params list        every parameter, as many as Hello says
  params set / get   a value set over the link is the value read back
  params set (bad)   out of the table's range: refused with the bound, nothing sent
  arm                refused on QEMU's synthetic ball sensor, with the reason
  record             N telemetry frames: consecutive sequence numbers and ticks,
                     nothing dropped (host's and board's counters)
  commands           a burst of 50 commands, all acknowledged in order

Every tool call and QEMU itself have time-outs; QEMU is killed at the end
whatever happens. Exit status 0 = pass, 1 = fail.
"""

import argparse
import csv
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time

failures = []


def check(cond, what):
    print(("ok    " if cond else "FAIL  ") + what, flush=True)
    if not cond:
        failures.append(what)
    return cond


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--qemu", required=True)
    ap.add_argument("--elf", required=True)
    ap.add_argument("--tool", required=True)
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--shift", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=100, help="the whole test's budget [s]")
    a = ap.parse_args()
    for path, what in ((a.elf, "--elf"), (a.tool, "--tool")):
        if not os.path.isfile(path):
            print(f"error: {what}: no such file: {path}", file=sys.stderr)
            return 2

    port = free_port()
    cmd = [a.qemu, "-M", "netduinoplus2", "-nographic", "-monitor", "none",
           "-serial", f"tcp:127.0.0.1:{port},server=on,wait=off",
           "-semihosting-config", "enable=on,target=native",
           "-icount", f"shift={a.shift},align=off,sleep=off", "-kernel", a.elf]
    print("$ " + " ".join(cmd), flush=True)
    qemu = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + a.timeout
    work = tempfile.mkdtemp(prefix="ballwheel_link_e2e_")
    spec = f"tcp:127.0.0.1:{port}"

    def tool(*args, timeout=30):
        left = max(1.0, min(timeout, deadline - time.monotonic()))
        argv = [a.tool, *args, "--port", spec, "--timeout", "5000"]
        print("$ " + " ".join(argv), flush=True)
        try:
            r = subprocess.run(argv, capture_output=True, text=True, timeout=left)
        except subprocess.TimeoutExpired:
            print("  (timed out: killed)")
            return -1, "", "timed out"
        print("  exit " + str(r.returncode))
        for line in (r.stdout.splitlines()[:8] + ["  ..."] if len(r.stdout.splitlines()) > 8 else r.stdout.splitlines()):
            print("  | " + line)
        for line in r.stderr.splitlines()[-6:]:
            print("  ! " + line)
        return r.returncode, r.stdout, r.stderr

    try:
        # QEMU listens once it has started.
        up = False
        while time.monotonic() < deadline - a.timeout / 2 and qemu.poll() is None:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                    up = True
                    break
            except OSError:
                time.sleep(0.1)
        if not check(up, f"QEMU listens on {spec}"):
            return 1

        code, out, err = tool("hello")
        check(code == 0 and "image       ballwheel_stm32f4_emulator" in out and "protocol 3" in out,
              "hello: the emulator image, protocol 3")
        check("clock       hsi (no PLL), core 16.000 MHz, tick 1000.000 Hz, link 941176 baud (+2.12 %, beyond the tolerance)"
              in out and "arming      allowed on any clock" in out and "supply      not low at boot" in out,
              f"hello: QEMU's clock, arming waived for the emulator image, the supply ({out.splitlines()[-3:]})")
        count = None
        for line in out.splitlines():
            if line.startswith("parameters  "):
                count = int(line.split()[1])
        check(count is not None and count > 0, f"hello: {count} parameters")

        code, out, err = tool("params", "list")
        rows = [l for l in out.splitlines() if " = " in l]
        check(code == 0 and len(rows) == count and f"{count} parameters, set hash" in out,
              f"params list: {len(rows)} rows, as Hello says ({count})")

        code, out, err = tool("params", "set", "controller.saturation_v=5", "controller.velocity_filter_cutoff_hz=40")
        check(code == 0 and "set 2 value(s)" in out, "params set: two values taken")
        code, out, err = tool("params", "get", "controller.saturation_v", "6")
        check(code == 0 and "controller.saturation_v" in out and "=            5 V" in out and "=           40 Hz" in out,
              "params get: 5 V and 40 Hz read back, by name and by id")
        code, out, err = tool("params", "set", "controller.saturation_v=25")
        check(code == 2 and "above the maximum 20 V" in err and "nothing sent" in err,
              "params set 25 V: refused with its bound (20 V), nothing sent")

        # QEMU's ball sensor is a ramp (+7 codes a conversion, 3.7 rad/s): outside the default window.
        code, out, err = tool("arm")
        check(code == 3 and ("arm refused_rate" in err or "arm refused_theta1" in err) and "outside the arming window" in err,
              "arm: refused on QEMU's synthetic sensor, with the reason")

        rec = os.path.join(work, "rec")
        seconds = a.frames / 1000.0
        code, out, err = tool("record", "--out", rec, "--duration", f"{seconds:g}", "--no-plots", timeout=60)
        if check(code == 0 and os.path.isfile(os.path.join(rec, "trajectory.csv")), "record: written"):
            with open(os.path.join(rec, "trajectory.csv")) as f:
                r = list(csv.DictReader(f))
            seqs = [int(x["seq"]) for x in r]
            ticks = [int(x["tick"]) for x in r]
            check(len(r) == a.frames, f"record: {len(r)} telemetry frames ({a.frames} asked for)")
            check(all((y - x) & 0xFFFF == 1 for x, y in zip(seqs, seqs[1:])), "consecutive sequence numbers")
            check(all(y - x == 1 for x, y in zip(ticks, ticks[1:])), "consecutive ticks: none dropped")
            with open(os.path.join(rec, "summary.json")) as f:
                s = json.load(f)
            link = s["link"]
            check(link["missing_ticks"] == 0 and link["host_counters"]["bad_frames"] == 0
                  and link["host_counters"]["lost_frames"] == 0
                  and link["board_during_recording"]["telemetry_dropped"] == 0,
                  "no bad frame, no frame lost, nothing the board dropped")
            check(link["parameters"]["controller.saturation_v"] == 5.0 and s["saturation_v"] == 5.0,
                  "the summary carries the parameter set in use (saturation 5 V)")
            check("bad frames from the board: 0; frames lost on the way: 0; missing ticks: 0" in err,
                  "record reports its counts in one line")

        code, out, err = tool("commands", *(["disarm", "reset", "zero"] * 17)[:50])
        check(code == 0 and "50 of 50 commands acknowledged in order (0 refused or not armed)" in out,
              "a burst of 50 commands, all acknowledged in order")
    finally:
        qemu.kill()
        try:
            _, qerr = qemu.communicate(timeout=10)
            if qerr:
                print("qemu: " + qerr.decode(errors="replace")[-1000:])
        except subprocess.TimeoutExpired:
            pass
        shutil.rmtree(work, ignore_errors=True)
    if failures:
        print(f"{len(failures)} check(s) failed")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Host-side tests of the STM32F4 image (run by ctest, tests/target/CMakeLists.txt).

  build       configure and build the cross image (toolchain file, Release,
              canaries on) into its own directory; the build itself prints the
              size report and fails on a heap or stack problem
  no-double   no double-precision helper is linked into either image
  double-canary   ... and that check rejects an image that does use a double
  malloc-canary   an image calling malloc does not link
  emulator    boot the emulator image in QEMU (netduinoplus2 = STM32F405) and
              check what it prints on USART1 (docs/emulator.md)
  board       boot the board image in QEMU: it stays idle with the amplifier
              off, the UART commands reach the loop, and 'a' is refused on
              QEMU's synthetic sensor (outside the arming window)
  cost        the instruction count of a tick under -icount against the budget

Every QEMU run has its own time-out; exit status 0 = pass, 1 = fail.
"""

import argparse
import os
import re
import subprocess
import sys
import threading
import time

failures = []


def check(cond, what):
    print(("ok    " if cond else "FAIL  ") + what)
    if not cond:
        failures.append(what)
    return cond


def done():
    if failures:
        print(f"{len(failures)} check(s) failed")
        return 1
    return 0


def run(cmd, timeout, **kw):
    print("$ " + " ".join(cmd), flush=True)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


# ------------------------------------------------------------------ builds
def cmd_build(a):
    cfg = run([a.cmake, "-S", a.source, "-B", a.image_dir, "-G", "Ninja",
               f"-DCMAKE_TOOLCHAIN_FILE={a.source}/cmake/toolchain-arm-none-eabi.cmake",
               "-DCMAKE_BUILD_TYPE=Release", "-DBALLWHEEL_TARGET_CANARIES=ON"], 300)
    print(cfg.stdout[-2000:], cfg.stderr[-4000:])
    if not check(cfg.returncode == 0, "the cross build configures"):
        return done()
    b = run([a.cmake, "--build", a.image_dir, "-j", "2"], 900)
    print(b.stdout[-6000:], b.stderr[-6000:])
    check(b.returncode == 0, "the images build (size report, heap and stack checks passed)")
    for img in ("ballwheel_stm32f4", "ballwheel_stm32f4_emulator"):
        check(os.path.isfile(os.path.join(a.image_dir, "firmware/target", img + ".elf")),
              f"{img}.elf exists")
        check(os.path.isfile(os.path.join(a.image_dir, "firmware/target", img + ".map")),
              f"{img}.map exists")
        # The build ran this after linking (not again when nothing changed): run it here too.
        r = run([sys.executable, a.report, "size", "--elf",
                 os.path.join(a.image_dir, "firmware/target", img + ".elf"),
                 "--objdump", a.objdump, "--cxxfilt", a.objdump.replace("objdump", "c++filt"),
                 "--ci-root", a.image_dir], 120)
        print(r.stdout, r.stderr)
        check(r.returncode == 0 and re.search(rf"{img}\.elf: stack worst case \d+ B of \d+ B",
                                              r.stdout) is not None,
              f"size report of {img}: stack bounded and within the reserve, no heap")
    return done()


def report(a, cmd, elf):
    return run([sys.executable, a.report, cmd, "--elf", elf, "--objdump", a.objdump], 120)


def cmd_no_double(a):
    for img in ("ballwheel_stm32f4", "ballwheel_stm32f4_emulator"):
        r = report(a, "no-double", os.path.join(a.image_dir, "firmware/target", img + ".elf"))
        print(r.stdout, r.stderr)
        check(r.returncode == 0, f"{img}: no double-precision function linked")
    return done()


def cmd_double_canary(a):
    b = run([a.cmake, "--build", a.image_dir, "--target", "ballwheel_canary_double"], 300)
    print(b.stdout[-3000:], b.stderr[-3000:])
    if not check(b.returncode == 0, "the double canary links"):
        return done()
    r = report(a, "no-double", os.path.join(a.image_dir, "firmware/target/ballwheel_canary_double.elf"))
    print(r.stdout, r.stderr)
    check(r.returncode == 1, "the no-double check rejects it")
    check("__aeabi_dmul" in r.stderr, "and names __aeabi_dmul")
    return done()


def cmd_malloc_canary(a):
    b = run([a.cmake, "--build", a.image_dir, "--target", "ballwheel_canary_malloc"], 300)
    out = b.stdout + b.stderr
    print(out[-3000:])
    check(b.returncode != 0, "an image calling malloc does not link")
    check("undefined reference to `__wrap_malloc'" in out, "the error names __wrap_malloc")
    return done()


# -------------------------------------------------------------------- QEMU
def qemu_cmd(a, elf, shift):
    return [a.qemu, "-M", "netduinoplus2", "-nographic", "-monitor", "none", "-serial", "stdio",
            "-semihosting-config", "enable=on,target=native",
            "-icount", f"shift={shift},align=off,sleep=off", "-kernel", elf]


def run_to_exit(a, elf, shift, timeout):
    """Runs an image that exits by itself; returns (status, lines)."""
    try:
        r = run(qemu_cmd(a, elf, shift), timeout, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        check(False, f"QEMU exits within {timeout} s")
        return None, []
    lines = r.stdout.replace("\r", "").splitlines()
    for l in lines:
        print("| " + l)
    if r.stderr.strip():
        print(r.stderr)
    return r.returncode, lines


def fields(line):
    return dict(kv.split("=", 1) for kv in line.split()[1:] if "=" in kv)


def status_lines(lines):
    return [fields(l) for l in lines if l.startswith("BW t=")]


def check_boot(lines):
    boot = [fields(l) for l in lines if l.startswith("BW boot ")]
    if not check(len(boot) == 1, "one boot line"):
        return None
    b = boot[0]
    # QEMU does not emulate the RCC (its registers read 0): the crystal and PLL
    # time-outs must expire and the image must carry on from the 16 MHz HSI.
    check(b.get("hse") == "timeout" and b.get("pll") == "timeout" and b.get("clk") == "hsi",
          "RCC not emulated: HSE and PLL time out, fallback to the HSI")
    check(b.get("sysclk_hz") == "16000000" and b.get("flash_ws") == "0",
          "on the HSI: 16 MHz and 0 flash wait states")
    # TIM2 at 1 kHz from a 16 MHz timer clock: PSC = 16 MHz / 1 MHz - 1, ARR = 1000 - 1.
    check(b.get("tick_psc") == "15" and b.get("tick_arr") == "999", "tick timer PSC 15, ARR 999")
    # 16 MHz / 115200 baud = 138.9 -> BRR 139 (RM0090 §30.3.4, OVER8 = 0).
    check(b.get("uart_brr") == "139", "USART1 BRR 139 for 115200 baud at 16 MHz")
    return b


def cmd_emulator(a):
    n = a.lines
    period = 100
    status, lines = run_to_exit(a, a.elf, a.shift, a.timeout)
    check(status == 0, "QEMU exits with status 0 (semihosting exit after the last line)")
    check_boot(lines)
    st = status_lines(lines)
    check(len(st) == n, f"{n} status lines")
    check([int(s.get("t", -1)) for s in st] == [period * (k + 1) for k in range(n)],
          f"status lines at ticks {period}, {2 * period}, ..., {n * period}: the 1 kHz interrupt ran {n * period} times")
    check(all(s.get("ticks") == str(period) for s in st),
          f"each status window counted exactly {period} interrupts")
    # The interrupt is periodic: successive entries are the same number of
    # SysTick counts apart, to one count (the counter is read once per entry).
    pmin = min(int(s["per_min"]) for s in st)
    pmax = max(int(s["per_max"]) for s in st)
    check(pmin > 0 and pmax - pmin <= 1, f"constant interrupt period ({pmin}..{pmax} SysTick counts)")
    check(all(s.get("ovr") == "0" for s in st), "no overrun")
    # QEMU's ADC never raises EOC: after 3 conversion time-outs the HAL latches
    # its sensor fault and holds the motor off, whatever the loop commands.
    check(all(s.get("hal") == "adc_timeout" and s.get("adc_to") == "3" for s in st),
          "ADC time-outs latch the HAL sensor fault after 3 ticks")
    check(all(s.get("amp") == "off" for s in st), "the amplifier is never enabled under a sensor fault")
    check(sum(int(s.get("law_ticks", 0)) for s in st) > 0, "the law's branch ran (balancing ticks)")
    modes = {s.get("mode") for s in st}
    check(modes <= {"balancing", "fault"}, f"the emulator image arms itself (modes {sorted(modes)})")
    end = [fields(l) for l in lines if l.startswith("BW end ")]
    check(len(end) == 1 and end[0].get("lines") == str(n) and end[0].get("ticks") == str(n * period),
          f"end line: {n} lines, {n * period} ticks")
    check(len(end) == 1 and end[0].get("uart_dropped") == "0" and end[0].get("snapshots_dropped") == "0",
          "no status byte or snapshot dropped")
    return done()


def cmd_cost(a):
    status, lines = run_to_exit(a, a.elf, a.shift, a.timeout)
    st = [s for s in status_lines(lines) if int(s.get("law_ticks", 0)) > 0]
    if not check(status == 0 and len(st) > 0, "emulator run with balancing ticks"):
        return done()
    # Under -icount shift=S every instruction advances virtual time by 2^S ns;
    # QEMU's SysTick counts that time at the netduinoplus2's 168 MHz.
    counts_per_insn = 0.168 * (2 ** a.shift)
    law_ticks = sum(int(s["law_ticks"]) for s in st)
    law_avg = sum(int(s["law_avg"]) * int(s["law_ticks"]) for s in st) / law_ticks / counts_per_insn
    law_max = max(int(s["law_max"]) for s in st) / counts_per_insn
    all_max = max(int(s["cyc_max"]) for s in status_lines(lines)) / counts_per_insn
    budget = 0.01 * 168e6 * 1e-3
    print(f"tick cost over {law_ticks} balancing ticks: {law_avg:.0f} instructions on average, "
          f"{law_max:.0f} at most; any tick at most {all_max:.0f}; "
          f"budget 1 % of 1 ms at 168 MHz = {budget:.0f} cycles")
    # The Cortex-M4 issues at most one instruction per cycle, so a tick of more
    # instructions than the budget has cycles certainly exceeds it (cycles =
    # instructions + wait states and multi-cycle instructions, docs/performance.md).
    check(law_max < budget, f"a balancing tick executes fewer than {budget:.0f} instructions ({law_max:.0f})")
    check(all_max < budget, f"every tick executes fewer than {budget:.0f} instructions ({all_max:.0f})")
    return done()


def cmd_board(a):
    """Interactive: reads lines while writing commands, then stops QEMU."""
    p = subprocess.Popen(qemu_cmd(a, a.elf, a.shift), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, bufsize=1)
    lines = []
    timer = threading.Timer(a.timeout, p.kill)
    timer.start()

    def next_status():
        for raw in p.stdout:
            l = raw.replace("\r", "").rstrip("\n")
            lines.append(l)
            print("| " + l, flush=True)
            if l.startswith("BW t="):
                return fields(l)
        return None

    def send(c):
        print(f"> {c}", flush=True)
        p.stdin.write(c)
        p.stdin.flush()

    def until(pred, limit):
        for _ in range(limit):
            s = next_status()
            if s is None:
                return None
            if pred(s):
                return s
        return None

    try:
        first = [next_status() for _ in range(3)]
        check(all(s is not None for s in first), "three status lines")
        check_boot(lines)
        first = [s for s in first if s]
        # Zero volts is the DAC code of 1.5 V at a 3.0 V reference: 4096 / 2 = 2048.
        check(all(s.get("mode") == "idle" and s.get("amp") == "off" and s.get("dac") == "2048"
                  for s in first), "the board image starts idle: amplifier off, DAC at the 0 V code")
        check(all(s.get("arm") == "none" for s in first), "no arm request before the first 'a'")
        # QEMU's ADC is a ramp of +7 codes per read (3.7 rad/s, sweeping +-1.08 rad):
        # never inside the arming window (|theta1| <= 0.15 rad, |theta1_dot| <=
        # 0.5 rad/s), so the command must reach the loop and be refused, with the
        # reason on the status line, the amplifier staying off.
        send("a")
        answered = until(lambda s: s.get("arm") != "none", 100)
        check(answered is not None and answered.get("arm") in ("refused_theta1", "refused_rate"),
              "the 'a' command reaches the loop, which refuses to arm outside its window "
              f"(arm={answered.get('arm') if answered else None})")
        check(answered is not None and answered.get("mode") == "idle" and answered.get("amp") == "off"
              and answered.get("dac") == "2048", "refused: still idle, amplifier off, 0 V")
        send("d")
        until(lambda s: True, 3)
        send("r")
        idle = until(lambda s: s.get("mode") == "idle", 100)
        check(idle is not None, "'d' then 'r' bring it back to idle")
        check(idle is not None and idle.get("amp") == "off" and idle.get("dac") == "2048",
              "idle again: amplifier off, 0 V")
    finally:
        timer.cancel()
        p.kill()
        p.wait()
    return done()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["build", "no-double", "double-canary", "malloc-canary",
                                        "emulator", "cost", "board"])
    ap.add_argument("--source")
    ap.add_argument("--image-dir")
    ap.add_argument("--cmake", default="cmake")
    ap.add_argument("--report")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    ap.add_argument("--qemu", default="qemu-system-arm")
    ap.add_argument("--elf")
    ap.add_argument("--lines", type=int, default=20)
    ap.add_argument("--shift", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=60)
    a = ap.parse_args()
    if a.command in ("emulator", "cost", "board") and not (a.elf and os.path.isfile(a.elf)):
        print(f"error: --elf: no such image: {a.elf}", file=sys.stderr)
        return 2
    return {"build": cmd_build, "no-double": cmd_no_double, "double-canary": cmd_double_canary,
            "malloc-canary": cmd_malloc_canary, "emulator": cmd_emulator, "cost": cmd_cost,
            "board": cmd_board}[a.command](a)


if __name__ == "__main__":
    sys.exit(main())

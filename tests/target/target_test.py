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
  fault       the fault-test image with one fault (--kind): the fault path stops
              the motor before it touches the stack, records, resets; the next
              boot prints the record (docs/emulator.md, docs/safety.md)
  stall       the fault-test image with main() stalled: the loop's watch on it
  adc-trigger the fault-test image with the board's hardware ADC trigger, which
              QEMU ignores: every sample stale, the loop's sensor_timeout

Every QEMU run has its own time-out; exit status 0 = pass, 1 = fail.
"""

import argparse
import math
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
    for img in ("ballwheel_stm32f4", "ballwheel_stm32f4_emulator", "ballwheel_stm32f4_fault_test"):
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
def qemu_cmd(a, elf, shift, arg=None, extra=()):
    semi = "enable=on,target=native" + (f",arg={arg}" if arg else "")
    return [a.qemu, "-M", "netduinoplus2", "-nographic", "-monitor", "none", "-serial", "stdio",
            "-semihosting-config", semi,
            "-icount", f"shift={shift},align=off,sleep=off", *extra, "-kernel", elf]


def run_to_exit(a, elf, shift, timeout, arg=None, extra=(), want_stderr=False):
    """Runs an image that exits by itself; returns (status, lines[, stderr])."""
    try:
        r = run(qemu_cmd(a, elf, shift, arg, extra), timeout, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        check(False, f"QEMU exits within {timeout} s")
        return (None, [], "") if want_stderr else (None, [])
    lines = r.stdout.replace("\r", "").splitlines()
    for l in lines:
        print("| " + l)
    if r.stderr.strip():
        print(r.stderr)
    return (r.returncode, lines, r.stderr) if want_stderr else (r.returncode, lines)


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
    # The ADC's trigger: TIM2's CC2 at ARR + 1 - lead. On the HSI PCLK2 is
    # 16 MHz, the ADC clock PCLK2 / 4 = 4 MHz (ADCPRE = 01), a conversion
    # 15 + 12 cycles = 6.75 us -> 7 us, plus the 3 us margin: 10 us = 10 counts
    # before the update at 1000 (RM0090 §13.5, docs/hardware.md). Read back
    # from the register QEMU stores.
    lead_us = math.ceil((15 + 12) / (16e6 / 4) * 1e6) + 3
    check(b.get("adc_ccr") == str(1000 - lead_us), f"TIM2 CCR2 {1000 - lead_us}: the conversion starts {lead_us} us before the tick")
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
    # SysTick counts apart, to one instruction (1.344 counts at shift 3: QEMU
    # takes the interrupt at its deadline when the core sleeps in WFI, at the
    # next instruction boundary when it runs) plus one count of the read's
    # quantization.
    pmin = min(int(s["per_min"]) for s in st)
    pmax = max(int(s["per_max"]) for s in st)
    check(pmin > 0 and pmax - pmin <= 2, f"constant interrupt period ({pmin}..{pmax} SysTick counts)")
    check(all(s.get("ovr") == "0" for s in st), "no overrun")
    # The emulator image starts each conversion by software (QEMU ignores the
    # board's TIM2 trigger and never sets EOC): no sample is stale, the
    # amplifier follows the loop (on while balancing, off in a fault).
    check(all(s.get("adc_to") == "0" for s in st), "no stale ball sample (the emulator's software start)")
    check(all((s.get("amp") == "on") == (s.get("mode") == "balancing") for s in st),
          "the amplifier is on exactly when the loop is balancing")
    check(all(s.get("origin") == "counter" for s in st), "no zero, no index under QEMU: the counter's origin")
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
    all_st = status_lines(lines)
    # The 1 % budget holds for every law regulating to the top (the board's use
    # today); tracking a reference (issue 13) has its own, stated bound below.
    st = [s for s in all_st if int(s.get("law_ticks", 0)) > 0 and s.get("ref", "none") == "none"]
    tracking = [s for s in all_st if int(s.get("law_ticks", 0)) > 0 and s.get("ref", "none") != "none"]
    if not check(status == 0 and len(st) > 0, "emulator run with balancing ticks"):
        return done()
    # Under -icount shift=S every instruction advances virtual time by 2^S ns;
    # QEMU's SysTick counts that time at the netduinoplus2's 168 MHz.
    counts_per_insn = 0.168 * (2 ** a.shift)
    law_ticks = sum(int(s["law_ticks"]) for s in st)
    law_avg = sum(int(s["law_avg"]) * int(s["law_ticks"]) for s in st) / law_ticks / counts_per_insn
    law_max = max(int(s["law_max"]) for s in st) / counts_per_insn
    all_max = max(int(s["cyc_max"]) for s in all_st if s.get("ref", "none") == "none") / counts_per_insn
    budget = 0.01 * 168e6 * 1e-3
    print(f"tick cost over {law_ticks} balancing ticks: {law_avg:.0f} instructions on average, "
          f"{law_max:.0f} at most; any tick at most {all_max:.0f}; "
          f"budget 1 % of 1 ms at 168 MHz = {budget:.0f} cycles")
    # The Cortex-M4 issues at most one instruction per cycle, so a tick of more
    # instructions than the budget has cycles certainly exceeds it (cycles =
    # instructions + wait states and multi-cycle instructions, docs/performance.md).
    check(law_max < budget, f"a balancing tick executes fewer than {budget:.0f} instructions ({law_max:.0f})")
    check(all_max < budget, f"every tick executes fewer than {budget:.0f} instructions ({all_max:.0f})")
    # The emulator image runs each law in turn (main.cpp's variants): the cost of
    # each, so that no law is hidden behind another's average.
    groups = {}
    for s in st + tracking:
        groups.setdefault((s.get("law", "?"), s.get("ref", "?")), []).append(s)
    want = {("linearizing", "none"), ("pole_placement", "none"), ("lqr", "none"),
            ("linearizing", "sinusoid"), ("lqr", "sinusoid")}
    check(want <= set(groups), f"every law ran ({sorted(groups)})")
    print("| law | reference | balancing ticks | instructions: average | at most |")
    print("|---|---|---|---|---|")
    for (law, ref), g in sorted(groups.items()):
        n = sum(int(s["law_ticks"]) for s in g)
        avg = sum(int(s["law_avg"]) * int(s["law_ticks"]) for s in g) / n / counts_per_insn
        mx = max(int(s["law_max"]) for s in g) / counts_per_insn
        print(f"| {law} | {ref} | {n} | {avg:.0f} | {mx:.0f} |")
        # Tracking a sinusoid in its fade-in (the reference's most expensive path:
        # the fade's polynomials, the product rule, the flat parametrisation's
        # asin and divisions) costs about 750 instructions more and exceeds the 1 %
        # target (docs/performance.md: an open item). Its bound: 1.25 % (2100).
        bound = budget if ref == "none" else 1.25 * budget
        check(mx < bound, f"{law}, reference {ref}: a balancing tick executes fewer than {bound:.0f} "
                          f"instructions ({mx:.0f})")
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
        # The board image's ADC is started by TIM2's compare event, which QEMU
        # does not model: no conversion ever completes, every sample is stale
        # (the HAL counts one per tick) and the data register reads 0
        # (hw/adc/stm32f2xx_adc.c returns a value only with SWSTART set), i.e.
        # theta1 = -1.08 rad, outside the arming window (|theta1| <= 0.15 rad):
        # the command must reach the loop and be refused, with the reason on
        # the status line, the amplifier staying off.
        check(all(int(s.get("adc_to", -1)) == int(s.get("t", 0)) for s in first),
              "every tick's sample stale under QEMU (adc_to = t)")
        send("a")
        answered = until(lambda s: s.get("arm") != "none", 100)
        check(answered is not None and answered.get("arm") == "refused_theta1",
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


# ------------------------------------------------------- fault-test image
def symbols(a, elf):
    """name -> (address, size) from the ELF's symbol table."""
    out = subprocess.run([a.objdump, "-t", elf], capture_output=True, text=True, check=True).stdout
    syms = {}
    for l in out.splitlines():
        m = re.match(r"^([0-9a-f]{8}) .{7} \S+\s+([0-9a-f]{8}) (\S+)$", l)
        if m:
            syms[m.group(3)] = (int(m.group(1), 16), int(m.group(2), 16))
    return syms


def disassembly(a, elf, name):
    out = subprocess.run([a.objdump, "-d", elf], capture_output=True, text=True, check=True).stdout
    body, on = [], False
    for l in out.splitlines():
        if re.match(rf"^[0-9a-f]+ <{re.escape(name)}>:$", l):
            on = True
            continue
        if on:
            if not l.strip():
                break
            m = re.match(r"^\s*([0-9a-f]+):\s+(?:[0-9a-f]{4}(?: [0-9a-f]{4})?)\s+(\S+)\s*(.*)$", l)
            if m:
                body.append((int(m.group(1), 16), m.group(2), m.group(3)))
    return body


# CFSR bits (ARM DUI 0553 §4.3.10).
DACCVIOL, MSTKERR, MMARVALID = 1 << 1, 1 << 4, 1 << 7
PRECISERR, BFARVALID = 1 << 9, 1 << 15
UNDEFINSTR, DIVBYZERO = 1 << 16, 1 << 25
NOT_STACKED = 0xFFFFFFFF
# The stop's stores, from docs/hardware.md: the DAC's 0 V code is mid-scale of
# the 3.0 V reference, 2048; GPIOD's BSRR drives PD10 (amplifier enable) and
# PD13 (its LED) low, bits 16 + n, and PD14 (fault LED) high, bit n.
STOP_DAC_CODE = 2048
STOP_BSRR = (1 << (16 + 10)) | (1 << (16 + 13)) | (1 << 14)


def fault_boots(a, kind, extra=()):
    status, lines, err = run_to_exit(a, a.elf, a.shift, a.timeout, arg=kind, extra=extra, want_stderr=True)
    check(status == 0, "QEMU exits with status 0: the fault reset the machine and the next boot ran to its end")
    check("Lockup" not in err and "fatal" not in err, "no CPU lockup, no QEMU fatal error")
    boots = [fields(l) for l in lines if l.startswith("BW boot ")]
    check(len(boots) == 2, "two boots: the fault's reset in between")
    if len(boots) != 2:
        return None
    check(boots[0].get("last_fault") == "none", "first boot: no fault recorded")
    check(len([l for l in lines if l.startswith("BW end ")]) == 1, "the second boot runs to its end (no second fault)")
    rec = boots[1]
    check(rec.get("stop") == "1", "the record says the handler got past its motor-off stores (stop=1)")
    return {k: int(v, 16) if v.startswith("0x") else v for k, v in rec.items()}


def check_stop_stores(a, log_path):
    """The handler's stores as QEMU executed them (-d unimp logs every access to an
    unmodelled device), and as the image's disassembly shows them."""
    text = open(log_path, encoding="utf-8", errors="replace").read().splitlines()
    dac = f"DAC: unimplemented device write (size 4, offset 0x008, value 0x{STOP_DAC_CODE:08x})"
    bsrr = f"GPIOD: unimplemented device write (size 4, offset 0x018, value 0x{STOP_BSRR:08x})"
    pairs = [i for i in range(len(text) - 1) if text[i] == dac and text[i + 1] == bsrr]
    check(len(pairs) == 1, "QEMU saw the fault path's two stores, back to back: DAC DHR12R1 = 2048 (0 V), "
                           f"GPIOD BSRR = 0x{STOP_BSRR:08x} (enable and its LED low, fault LED high)")
    body = disassembly(a, a.elf, "ballwheel_fault_entry")
    stores = [i for i, (_, m, _) in enumerate(body) if m.startswith("str")]
    sp_use = [i for i, (_, m, ops) in enumerate(body)
              if m.startswith(("push", "stmdb", "vpush")) or re.search(r"\bsp\b", ops)]
    check(len(stores) >= 2 and all(i > stores[1] for i in sp_use),
          "the entry's disassembly: its two stores come before any use of SP "
          f"({[m + ' ' + o for _, m, o in body[:6]]})")
    for vec in ("HardFault_Handler", "MemManage_Handler", "BusFault_Handler", "UsageFault_Handler", "NMI_Handler",
                "PVD_IRQHandler", "Unexpected_Handler"):
        b = disassembly(a, a.elf, vec)
        check(len(b) == 1 and b[0][1].startswith("b") and "ballwheel_fault_entry" in b[0][2],
              f"{vec} is one branch to the entry")


def cmd_fault(a):
    syms = symbols(a, a.elf)
    k = a.kind
    extra = ()
    log = None
    if k == "stack_overflow":
        log = os.path.join(a.work_dir or ".", "qemu-unimp.log")
        extra = ("-d", "unimp", "-D", log)
    r = fault_boots(a, k, extra)
    if r is None:
        return done()
    exc, cfsr = int(r.get("last_fault", "exc0")[3:]), r.get("cfsr", 0)

    def pc_in(name):
        addr, size = syms[name]
        return addr <= r.get("pc", 0) < addr + max(size, 2)

    if k == "stack_overflow":
        guard = syms["_sguard"][0]
        stack = syms["_sstack"][0]
        # The push that ran into the guard is a MemManage (DACCVIOL); the frame
        # the core then tried to push faulted too (MSTKERR). If that escalates,
        # it is a HardFault (FORCED); either way the handler ran.
        check(exc in (3, 4), f"MemManage (or its escalation to HardFault): exc{exc}")
        check(cfsr & (DACCVIOL | MSTKERR | MMARVALID) == DACCVIOL | MSTKERR | MMARVALID,
              f"CFSR 0x{cfsr:08x}: data access violation, stacking error, MMFAR valid")
        check(guard <= r.get("mmfar", 0) < stack, f"MMFAR 0x{r.get('mmfar', 0):08x} in the guard "
                                                   f"0x{guard:08x}..0x{stack:08x}")
        check(r.get("sp", 0) < stack, "the SP at the handler's entry was below the stack: an overflow")
        check(r.get("pc") == NOT_STACKED, "no frame could be stacked, and the record says so")
        check_stop_stores(a, log)
    elif k == "null_pointer":
        check(exc == 4, f"MemManage: exc{exc}")
        check(cfsr == DACCVIOL | MMARVALID, f"CFSR 0x{cfsr:08x}: data access violation, MMFAR valid")
        check(r.get("mmfar") == 4, f"MMFAR 0x{r.get('mmfar', 0):08x}: the null pointer's field at 4")
        check(r.get("pc") != NOT_STACKED and 0x0800_0000 <= r.get("pc", 0) < 0x0810_0000,
              f"the stacked PC 0x{r.get('pc', 0):08x} is in the image's flash")
    elif k == "bad_address":
        check(exc == 5, f"BusFault: exc{exc}")
        check(cfsr == PRECISERR | BFARVALID, f"CFSR 0x{cfsr:08x}: precise data bus error, BFAR valid")
        check(r.get("bfar") == 0x4008_0000, f"BFAR 0x{r.get('bfar', 0):08x}: the bad address 0x40080000")
    elif k == "undefined_instruction":
        check(exc == 6, f"UsageFault: exc{exc}")
        check(cfsr == UNDEFINSTR, f"CFSR 0x{cfsr:08x}: undefined instruction")
        addr = syms["ballwheel_fault_test_undefined"][0] & ~1
        check(r.get("pc") == addr, f"the stacked PC 0x{r.get('pc', 0):08x} is the udf at 0x{addr:08x}")
    elif k == "divide_by_zero":
        check(exc == 6, f"UsageFault: exc{exc}")
        check(cfsr == DIVBYZERO, f"CFSR 0x{cfsr:08x}: divide by zero (DIV_0_TRP set)")
        body = {addr: m for addr, m, _ in disassembly(a, a.elf, "ballwheel_fault_test_divide")}
        check(pc_in("ballwheel_fault_test_divide") and body.get(r.get("pc", 0), "").startswith("sdiv"),
              f"the stacked PC 0x{r.get('pc', 0):08x} is the sdiv ({body})")
    elif k == "pvd":
        check(exc == 17, f"the PVD interrupt (IRQ 1, exception 17): exc{exc}")
        check(cfsr == 0 and r.get("hfsr") == 0, "no fault status: an interrupt, not a fault")
        check(pc_in("ballwheel_fault_test_pend_pvd"), f"it preempted the code that pended it (PC 0x{r.get('pc', 0):08x})")
    else:
        check(False, f"unknown kind {k}")
    return done()


def cmd_stall(a):
    status, lines = run_to_exit(a, a.elf, a.shift, a.timeout, arg="main_stall")
    check(status == 0, "QEMU exits with status 0")
    stalls = [fields(l) for l in lines if l.startswith("BW stall ")]
    if not check(len(stalls) == 2, "two stalls of main()"):
        return done()
    short, long_ = stalls
    # The documented bound: 100 ticks (100 ms) of silence tolerated, the 101st
    # faults. main() passed last at `from` or one tick after it (a tick can
    # fall between the pass and the read of the count).
    check(short.get("ticks") == "60" and short.get("fault_tick") == "0", "a 60-tick stall: no fault")
    d = int(long_.get("fault_tick", 0)) - int(long_.get("from", 0))
    check(long_.get("ticks") == "150" and 101 <= d <= 102,
          f"a 150-tick stall: main_loop_stalled {d} ticks after main()'s last pass (101 or 102)")
    return done()


def cmd_adc_trigger(a):
    status, lines = run_to_exit(a, a.elf, a.shift, a.timeout, arg="board_adc_trigger")
    check(status == 0, "QEMU exits with status 0")
    check_boot(lines)
    st = status_lines(lines)
    if not check(len(st) == 3, "three status lines"):
        return done()
    # QEMU's ADC ignores EXTEN/EXTSEL and the timer has no compare event: no
    # conversion ever completes, so every tick's sample is stale; the loop,
    # armed by the emulator image at every tick, faults sensor_timeout in that
    # tick, and the law never runs; reset_fault() clears it (the next tick arms).
    check(all(s.get("mode") == "fault" and s.get("fault") == "sensor_timeout" for s in st),
          "every status line: fault=sensor_timeout")
    check([s.get("adc_to") for s in st] == ["100", "200", "300"], "one stale sample per tick, counted by the HAL")
    check(all(s.get("law_ticks") == "0" and s.get("amp") == "off" and s.get("dac") == "2048" for s in st),
          "the law never runs: 0 V, amplifier off")
    return done()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["build", "no-double", "double-canary", "malloc-canary",
                                        "emulator", "cost", "board", "fault", "stall", "adc-trigger"])
    ap.add_argument("--kind")
    ap.add_argument("--work-dir")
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
    if a.command in ("emulator", "cost", "board", "fault", "stall", "adc-trigger") and not (a.elf and os.path.isfile(a.elf)):
        print(f"error: --elf: no such image: {a.elf}", file=sys.stderr)
        return 2
    return {"build": cmd_build, "no-double": cmd_no_double, "double-canary": cmd_double_canary,
            "malloc-canary": cmd_malloc_canary, "emulator": cmd_emulator, "cost": cmd_cost,
            "board": cmd_board, "fault": cmd_fault, "stall": cmd_stall,
            "adc-trigger": cmd_adc_trigger}[a.command](a)


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Host-side tests of the STM32F4 image (run by ctest, tests/target/CMakeLists.txt).

  build       configure and build the cross image (toolchain file, Release,
              canaries on) into its own directory; the build itself prints the
              size report and fails on a heap or stack problem
  no-double   no double-precision helper is linked into either image
  double-canary   ... and that check rejects an image that does use a double
  malloc-canary   an image calling malloc does not link
  link        the emulator image in QEMU (netduinoplus2 = STM32F405) over the
              link on USART1 (docs/link.md), --check hello | params | telemetry
              | commands: Hello's fields; params list/get/set/save and a
              parameter that changes what the image does; N telemetry frames,
              consecutive, each field against its independent value; a burst
              of 50 commands, all acknowledged in order
  board       boot the board image in QEMU: it stays idle at 0 V, the link's
              commands reach the loop, arm is refused on QEMU's 16 MHz clock
              (not the planned one: refused_clock), a save meets no flash
  cost        the instruction count of a tick with telemetry on, under -icount
  fault       the fault-test image with one fault (--kind): the fault path stops
              the motor before it touches the stack, records, resets; the next
              boot's Hello carries the record (docs/emulator.md, docs/safety.md)
  stall       the fault-test image with main() stalled: the loop's watch on it
  adc-trigger the fault-test image with the board's hardware ADC trigger, which
              QEMU ignores: every sample stale, the loop's sensor_timeout
  supply      the fault-test image with the PVD's output set from boot: one
              boot, Hello says so, every arm refused (refused_supply_low)
  timing      a burst of 200 requests while the emulator image balances with
              the tracking law: all answered in order, no tick late; then the
              interrupts' worst case, checked against docs/performance.md

Every QEMU run has its own time-out; exit status 0 = pass, 1 = fail.
"""

import argparse
import math
import os
import re
import struct
import subprocess
import sys
import threading
import time
import zlib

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
    # The flash driver's RAM-resident routine (hal/stm32f4/flash.cpp) may call
    # nothing: code in flash cannot be fetched while the flash erases.
    # The linker script places .ramfunc in .data (copied to RAM at reset).
    elf = os.path.join(a.image_dir, "firmware/target/ballwheel_stm32f4.elf")
    out = subprocess.run([a.objdump, "-D", "-j", ".data", elf], capture_output=True, text=True).stdout
    body, on = [], False
    for l in out.splitlines():
        if re.match(r"^[0-9a-f]+ <.*ram_operation.*>:$", l):
            on = True
        elif on and not l.strip():
            break
        elif on and re.match(r"^\s*[0-9a-f]+:", l):
            body.append(l)
    calls = [l.strip() for l in body if re.search(r"\t(bl|blx|bx|b\.w)\t", l) and "\tbx\tlr" not in l]
    check(len(body) > 10 and not calls, f"the RAM-resident flash routine ({len(body)} instructions) calls nothing "
                                        f"outside RAM ({calls[:3]})")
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
# The image speaks only the link on USART1 (QEMU's serial0, here stdio):
# binary frames, decoded by link_codec.py, written from docs/link.md
# independently of the C++. The fault-test image's reports (stalls, its end
# line) come through semihosting on QEMU's stderr.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import link_codec as lc  # noqa: E402

# Numbers from docs/hardware.md and the paper (Table 1), not from the image:
ADC_VOLTS_PER_CODE = 3.0 / 4096       # 12-bit ADC, 3.0 V reference
ADC_ZERO_V = 1.5                      # conditioning offset at theta1 = 0
BALL_RAD_PER_ADC_V = 1.0 / (0.1507 * 9.2)  # conditioning gain x Fig. 3's 9.2 V/rad
BALL_MASS_KG, GRAVITY, WHEEL_R_M, BALL_R_M = 0.042, 9.81, 0.075, 0.011
ZERO_VOLT_DAC_CODE = 2048             # 1.50 V of 3.0 V: 0 V at the amplifier
TICK_BUDGET_INSNS = 0.01 * 168e6 * 1e-3   # 1 % of the 1 ms period at 168 MHz
TICK_LIMIT_INSNS = 1.3 * 884              # issue 14: 1.3 x the 884 before issue 10


def qemu_cmd(a, elf, shift, arg=None, extra=()):
    semi = "enable=on,target=native" + (f",arg={arg}" if arg else "")
    return [a.qemu, "-M", "netduinoplus2", "-nographic", "-monitor", "none", "-serial", "stdio",
            "-semihosting-config", semi,
            "-icount", f"shift={shift},align=off,sleep=off", *extra, "-kernel", elf]


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


class Board:
    """A QEMU run of an image, talked to over the link: frames out on stdin,
    frames in from stdout (a reader thread), semihosting text on stderr (a
    second one). close() returns only once both readers have
    read to QEMU's end of output, so that a check after it sees every frame
    and line QEMU wrote, however loaded the machine."""

    def __init__(self, a, elf, arg=None, extra=()):
        cmd = qemu_cmd(a, elf, a.shift, arg, extra)
        print("$ " + " ".join(cmd), flush=True)
        self.p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.deframer = lc.Deframer()
        self.messages = []      # (name, fields) in arrival order
        self.undecodable = []
        self.stderr = []
        self.cv = threading.Condition()
        self.seq = 0
        self.killer = threading.Timer(a.timeout, self.p.kill)
        self.killer.start()
        self.readers = [threading.Thread(target=self._read, daemon=True),
                        threading.Thread(target=self._read_err, daemon=True)]
        for t in self.readers:
            t.start()

    def _read(self):
        while True:
            chunk = os.read(self.p.stdout.fileno(), 65536)
            if not chunk:
                break
            frames = self.deframer.feed(chunk)
            with self.cv:
                for f in frames:
                    try:
                        self.messages.append(lc.decode(f))
                    except lc.DecodeError as e:
                        self.undecodable.append((f, str(e)))
                self.cv.notify_all()
        with self.cv:
            self.cv.notify_all()

    def _read_err(self):
        for raw in self.p.stderr:
            line = raw.decode(errors="replace").rstrip("\n")
            print("! " + line, flush=True)
            with self.cv:
                self.stderr.append(line)
                self.cv.notify_all()

    def write(self, data):
        self.p.stdin.write(data)
        self.p.stdin.flush()

    def send(self, _request, **fields):
        """Sends a request with the next sequence number; returns that number."""
        self.seq = (self.seq + 1) & 0xFFFF
        self.write(lc.request(_request, self.seq, **fields))
        return self.seq

    def wait(self, pred, timeout=20.0, start=0):
        """The first message from index `start` on for which pred(name, fields) holds, or None."""
        end = time.time() + timeout
        with self.cv:
            i = start
            while True:
                while i < len(self.messages):
                    if pred(*self.messages[i]):
                        return self.messages[i]
                    i += 1
                left = end - time.time()
                if left <= 0 or self.p.poll() is not None and i >= len(self.messages):
                    return None
                self.cv.wait(min(left, 0.2))

    def ask(self, _request, answers, timeout=20.0, **fields):
        """Sends a request; its answer (a message named in `answers` carrying its
        sequence number, if that message has one, or a Nack that does), or None."""
        mark = len(self.messages)
        seq = self.send(_request, **fields)
        return self.wait(lambda n, m: (n in answers or n == "Nack") and m.get("request_sequence", seq) == seq,
                         timeout, mark)

    def hello(self, timeout=20.0):
        mark = len(self.messages)
        self.write(b"\x00" + lc.request("HelloRequest", 0))  # exempt from the replay check
        return self.wait(lambda n, m: n == "Hello", timeout, mark)

    def telemetry(self, count, timeout=60.0, start=None):
        """`count` Telemetry messages from `start` (default: now) on."""
        mark = len(self.messages) if start is None else start
        end = time.time() + timeout
        with self.cv:
            while time.time() < end and self.p.poll() is None:
                t = [m for n, m in self.messages[mark:] if n == "Telemetry"]
                if len(t) >= count:
                    return t[:count]
                self.cv.wait(0.2)
            return [m for n, m in self.messages[mark:] if n == "Telemetry"][:count]

    def exit_status(self, timeout):
        try:
            return self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def close(self):
        self.killer.cancel()
        if self.p.poll() is None:
            self.p.kill()
        self.p.wait()
        self.join_readers()

    def join_readers(self, timeout=30.0):
        """Waits until both readers met the end of QEMU's output (it exited)."""
        end = time.time() + timeout
        for t in self.readers:
            t.join(max(0.0, end - time.time()))
        if any(t.is_alive() for t in self.readers):
            check(False, "QEMU's output read to its end within 30 s of its exit")


def docs_parameter_table(source):
    """The parameter table of docs/link.md: [(id, name, unit, type, min, max, default)]."""
    rows = []
    text = open(os.path.join(source, "docs", "link.md"), encoding="utf-8").read()
    block = text.split("<!-- generated: parameters")[1].split("<!-- end: parameters -->")[0]
    for line in block.splitlines():
        m = re.match(r"^\| (\d+) \| `([^`]+)` \| ([^|]+) \| (\w+) \| ([^|]+) \| ([^|]+) \| ([^|]+) \|", line)
        if m:
            rows.append((int(m.group(1)), m.group(2), m.group(3).strip(), m.group(4),
                         float(m.group(5)), float(m.group(6)), float(m.group(7))))
    return rows


def set_hash(values):
    """docs/link.md: CRC-32/ISO-HDLC over every row in table order, its id (u16)
    and its value (float bits, +0 for zero), little-endian."""
    data = b"".join(struct.pack("<Hf", pid, v if v != 0 else 0.0) for pid, v in values)
    return zlib.crc32(data) & 0xFFFFFFFF


def close(x, y, rel=1e-5, abs_=1e-6):
    return math.isfinite(x) and abs(x - y) <= max(abs_, rel * abs(y))


# QEMU models no RCC: the clock code falls back to the 16 MHz HSI without its
# PLL (docs/emulator.md), where USART1's nearest divider is 16 MHz / 921600 =
# 17.4 -> 17: 941 176 baud, 2.1 % fast, beyond the 1.5 % the board accepts.
QEMU_CORE_HZ = 16_000_000
QEMU_BAUD = round(QEMU_CORE_HZ / round(QEMU_CORE_HZ / 921600))


def check_hello(h, image, build_suffix="", waived=True):
    """Hello's fields against what the image must say about itself under QEMU.
    waived: an image that arms on any clock (emulator, PIL), saying so."""
    if not check(h is not None, "a Hello arrives"):
        return
    check(h["protocol_version"] == lc.PROTOCOL_VERSION, f"protocol version {lc.PROTOCOL_VERSION}")
    check(h["image_name"] == image, f"image name {h['image_name']!r}")
    check(h["build_type"] == "Release" + build_suffix, f"build type {h['build_type']!r}")
    check(re.fullmatch(r"[0-9a-f]{7,40}(\+dirty)?|[0-9a-f]{7,34}\+dirty|unknown", h["git_hash"]) is not None,
          f"git hash {h['git_hash']!r}")
    # QEMU models no RCC: no reset flag is ever set.
    check(h["reset_cause"] == "none", f"reset cause {h['reset_cause']!r} (QEMU sets no RCC_CSR flag)")
    check(h["tick_period_us"] == 1000, "tick period 1000 us (1 kHz)")
    check(lc.CLOCK_SOURCES.get(h["clock_source"]) == "hsi" and h["core_clock_hz"] == QEMU_CORE_HZ,
          f"clock: the HSI at 16 MHz, QEMU having no RCC ({h['clock_source']}, {h['core_clock_hz']} Hz)")
    check(h["tick_rate_millihz"] == 1_000_000, f"tick rate 1 kHz from the HSI's timer clock ({h['tick_rate_millihz']} mHz)")
    check(h["uart_baud"] == QEMU_BAUD, f"link {h['uart_baud']} baud: 16 MHz / 17")
    want = lc.BOARD_CLOCK_CHECK_WAIVED if waived else 0
    check(h["board_flags"] == want,
          f"flags 0x{h['board_flags']:02x}: not the planned clock, the baud out of tolerance, "
          f"{'the clock check waived' if waived else 'so arming is refused'}, the supply not low at boot")


def link_session(a, elf=None):
    b = Board(a, elf or a.elf)
    boot = b.wait(lambda n, m: n == "Hello", 20)
    return b, boot


def cmd_link(a):
    """The emulator image over the link (docs/link.md): --check hello | params | telemetry | commands."""
    b, boot = link_session(a)
    try:
        if not check(boot is not None, "the image announces itself: an unsolicited Hello at boot"):
            return done()
        {"hello": link_hello, "params": link_params, "telemetry": link_telemetry,
         "commands": link_commands}[a.check](a, b, boot[1])
        check(not b.undecodable, f"every frame from the board decodes ({b.undecodable[:3]})")
        check(all(v == 0 for v in b.deframer.bad.values()), f"no bad frame from the board ({b.deframer.bad})")
    finally:
        b.close()
    return done()


def link_hello(a, b, boot):
    table = docs_parameter_table(a.source)
    check_hello(boot, "ballwheel_stm32f4_emulator", "+RAMflash")
    check(boot["_sequence"] == 0 and boot["uptime_ticks"] <= 1, "the boot Hello is the board's first frame, before the first tick")
    check(boot["param_count"] == len(table) == 46, f"{len(table)} parameters, as docs/link.md lists")
    check(boot["param_source"] == 0 and boot["param_load_detail"] == 0 and boot["param_generation"] == 0,
          "parameters: the defaults (the emulator's RAM-backed sectors start erased: no valid slot)")
    want = set_hash([(r[0], f32(r[6])) for r in table])
    check(boot["param_set_hash"] == want,
          f"the set hash 0x{boot['param_set_hash']:08x} is the CRC-32 of docs/link.md's defaults (0x{want:08x})")
    check(not boot["fault_valid"], "no previous fault recorded on a cold boot")
    check(boot["log_decimation"] == 0, "telemetry off until asked for")
    h = b.hello()
    check(h is not None and h[1]["uptime_ticks"] >= boot["uptime_ticks"] and h[1]["_sequence"] == 1,
          f"a HelloRequest is answered: uptime counting, the board's second frame ({h})")
    # Sequence numbers: a request newer than the last accepted one is taken, a
    # replayed one refused (Nack replayed) and never applied.
    b.seq = 40
    ack = b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["disarm"], arg=0)
    check(ack is not None and ack[0] == "CommandAck", "a command at sequence 41 is applied")
    h = b.hello()
    check(h is not None and h[1]["next_rx_sequence"] == 42, "Hello says the board takes 42 next")
    b.seq = 40
    nack = b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["disarm"], arg=0)
    check(nack is not None and nack[0] == "Nack" and lc.NACK_REASONS.get(nack[1]["reason"]) == "replayed",
          f"the same sequence again is refused as replayed ({nack})")
    # A corrupted frame (one bit of its CRC flipped) is counted, never answered.
    b.seq = 50
    body = struct.pack("<BBHBH", lc.PROTOCOL_VERSION, 0x02, 51, lc.COMMANDS["arm"], 0)
    body += struct.pack("<H", lc.crc16_ccitt_false(body) ^ 0x0100)
    b.write(lc.cobs_encode(body) + b"\x00")
    c = b.ask("CountersRequest", ("Counters",))
    check(c is not None and c[0] == "Counters" and c[1]["crc_errors"] == 1,
          f"the corrupted frame counted as a CRC error ({c[1] if c else None})")
    check(c is not None and c[1]["commands_received"] == 1 and c[1]["commands_applied"] == 1,
          "and not applied: one command received and applied in all")
    check(c is not None and c[1]["rx_overruns"] == 0, "no received byte lost")


def link_params(a, b, boot):
    table = docs_parameter_table(a.source)
    mark = len(b.messages)
    seq = b.send("ParamListRequest")
    end = b.wait(lambda n, m: n == "ParamListEnd" and m["request_sequence"] == seq, 30, mark)
    infos = [m for n, m in b.messages[mark:] if n == "ParamInfo" and m["request_sequence"] == seq]
    if not check(end is not None and len(infos) == len(table), f"params list: {len(infos)} ParamInfo, then ParamListEnd"):
        return
    check(end[1]["count"] == len(table) and end[1]["param_set_hash"] == boot["param_set_hash"],
          "ParamListEnd: the count and the set's hash")
    kinds = {0: "float", 1: "integer", 2: "sign", 3: "bool", 4: "enum"}
    mismatches = []
    for i, (info, row) in enumerate(zip(infos, table)):
        pid, name, unit, typ, lo, hi, default = row
        ok = (info["index"] == i and info["count"] == len(table) and info["id"] == pid and info["name"] == name
              and info["unit"] == unit and kinds.get(info["type"]) == typ
              and close(info["minimum"], lo, 1e-4) and close(info["maximum"], hi, 1e-4)
              and close(info["default_value"], default, 1e-4) and close(info["value"], default, 1e-4))
        if not ok:
            mismatches.append((row, info))
    check(not mismatches, f"every ParamInfo matches docs/link.md's row (id, name, unit, type, range, default) {mismatches[:2]}")

    # Out of range: refused with the bound, nothing changed.
    nack = b.ask("ParamSetRequest", ("ParamSetAck",), values=[{"id": 0, "name": "controller.saturation_v", "value": 25.0}])
    check(nack is not None and nack[0] == "Nack" and lc.NACK_REASONS.get(nack[1]["reason"]) == "above_maximum"
          and nack[1]["param_id"] == 5 and nack[1]["bound_kind"] == 2 and nack[1]["bound"] == 20.0,
          f"saturation 25 V refused: above the maximum, bound 20 V ({nack})")
    got = b.ask("ParamGetRequest", ("ParamInfo",), id=5, name="")
    check(got is not None and got[0] == "ParamInfo" and got[1]["value"] == 20.0, "and still 20 V")

    # Arming on QEMU's synthetic ball sensor (a ramp of +7 codes per sample:
    # 3.7 rad/s) with the default window (0.15 rad, 0.5 rad/s): refused.
    b.send("LogControl", decimation=1)
    ack = b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["arm"], arg=0)
    refused = ack is not None and ack[0] == "CommandAck" and lc.ARM.get(ack[1]["arm"], "?").startswith("refused")
    check(refused, f"arm refused with the defaults ({lc.ARM.get(ack[1]['arm']) if ack and ack[0] == 'CommandAck' else ack})")
    if refused:
        t = b.wait(lambda n, m: n == "Telemetry" and m["tick"] == ack[1]["tick"], 10)
        if check(t is not None, "the telemetry of the arm's tick"):
            t = t[1]
            why = "refused_theta1" if abs(t["theta1_rad"]) > f32(0.15) else "refused_rate" if abs(t["theta1_dot_rad_s"]) > f32(0.5) else "armed"
            check(lc.ARM[ack[1]["arm"]] == why and t["mode"] == 0 and t["dac_code"] == ZERO_VOLT_DAC_CODE,
                  f"the reason is that tick's measurement (|theta1| {abs(t['theta1_rad']):.3f} rad, "
                  f"|theta1_dot| {abs(t['theta1_dot_rad_s']):.2f} rad/s: {why}); still idle at 0 V")

    # The arming window opened through the link changes what the image does.
    values = [{"id": 0, "name": "controller.arm_max_abs_theta1_rad", "value": 1.5},
              {"id": 9, "name": "", "value": 20.0}]
    sack = b.ask("ParamSetRequest", ("ParamSetAck",), values=values)
    new = [(r[0], f32(1.5) if r[0] == 8 else f32(20.0) if r[0] == 9 else f32(r[6])) for r in table]
    check(sack is not None and sack[0] == "ParamSetAck" and sack[1]["count"] == 2 and sack[1]["param_set_hash"] == set_hash(new),
          f"params set: both values taken, the new set's hash (0x{set_hash(new):08x}) ({sack})")
    got = b.ask("ParamGetRequest", ("ParamInfo",), id=0, name="controller.arm_max_abs_theta1_dot_rad_s")
    check(got is not None and got[0] == "ParamInfo" and got[1]["value"] == 20.0 and got[1]["id"] == 9, "params get by name: 20 rad/s")
    # Granted, the loop balances while |theta1| < 0.9 rad (controller.max_abs_theta1_rad)
    # and faults theta1_out_of_range beyond: QEMU's ramp crosses both, so re-arm until a
    # grant lands inside.
    granted, balancing = [], None
    for _ in range(60):
        b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["reset"], arg=0)
        ack = b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["arm"], arg=0)
        if ack is None or ack[0] != "CommandAck" or lc.ARM.get(ack[1]["arm"]) != "armed":
            continue
        t = b.wait(lambda n, m: n == "Telemetry" and m["tick"] == ack[1]["tick"], 10)
        if t is None:
            continue
        granted.append(t[1])
        if t[1]["mode"] == 1:
            balancing = t[1]
            break
    check(granted and all(lc.MODES[m["mode"]] == "balancing" or (lc.FAULTS[m["fault"]] == "theta1_out_of_range"
                                                                  and abs(m["theta1_rad"]) > f32(0.9))
                          for m in granted),
          f"with the window opened, arm is granted: balancing at once, or theta1_out_of_range where |theta1| > 0.9 rad "
          f"({[(m['tick'], m['mode'], m['fault'], round(m['theta1_rad'], 3)) for m in granted][:4]})")
    check(balancing is not None and balancing["law_flags"] != 0 or balancing is not None and balancing["law_v"] != 0.0,
          f"telemetry shows the loop balancing, the law evaluated: the parameter changed what the image does ({balancing})")
    b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["disarm"], arg=0)
    save = b.ask("ParamSaveRequest", ("ParamSaveAck",))
    check(save is not None and save[0] == "ParamSaveAck" and save[1]["slot"] == 0 and save[1]["generation"] == 1
          and save[1]["param_set_hash"] == set_hash(new),
          f"params save into the RAM-backed sectors: slot 0, generation 1, the set's hash ({save})")


def link_telemetry(a, b, boot):
    n = a.frames
    ack = b.ask("LogControl", ("LogAck",), decimation=1)
    if not check(ack is not None and ack[0] == "LogAck" and ack[1]["decimation"] == 1, "LogControl 1: every tick"):
        return
    t = b.telemetry(n, timeout=a.timeout - 10, start=0)
    check(len(t) == n, f"{n} telemetry frames ({len(t)})")
    if not t:
        return
    seqs = [m["_sequence"] for m in t]
    ticks = [m["tick"] for m in t]
    check(all((y - x) & 0xFFFF == 1 for x, y in zip(seqs, seqs[1:])), "consecutive sequence numbers: no frame lost")
    check(all(y - x == 1 for x, y in zip(ticks, ticks[1:])), "consecutive ticks: every tick logged, none dropped")
    check(ticks[0] == ack[1]["tick"], "the first logged tick is the one LogAck names")
    c = b.ask("CountersRequest", ("Counters",))
    check(c is not None and c[0] == "Counters" and c[1]["telemetry_dropped"] == 0 and c[1]["rx_overruns"] == 0,
          f"the board dropped no telemetry and lost no byte ({c[1] if c else None})")
    # Each field against its independent value (idle: the law does not run).
    bad = []
    for m in t:
        theta1 = (m["adc_code"] * ADC_VOLTS_PER_CODE - ADC_ZERO_V) * BALL_RAD_PER_ADC_V
        n16 = BALL_MASS_KG * GRAVITY * math.cos(m["theta1_rad"]) - \
            BALL_MASS_KG * (WHEEL_R_M + BALL_R_M) * m["theta1_dot_rad_s"] ** 2
        ok = (m["mode"] == 0 and m["fault"] == 0 and m["law_v"] == 0.0 and m["commanded_v"] == 0.0
              and m["dac_code"] == ZERO_VOLT_DAC_CODE and close(m["theta1_rad"], theta1, 1e-5, 2e-6)
              and close(m["normal_force_n"], n16, 1e-4, 1e-5) and 0 < m["tick_cycles"] < 0x1000000)
        if not ok:
            bad.append(m)
    check(not bad, "every frame: idle at the 0 V DAC code; theta1 is the ADC code through docs/hardware.md's "
                   f"conversion; N is (16) of theta1 and its rate; the tick's cost is counted ({bad[:1]})")
    # QEMU's ball 'sensor' is a ramp of +7 codes per conversion.
    steps = [(y["adc_code"] - x["adc_code"]) % 4096 for x, y in zip(t, t[1:])]
    check(sum(1 for s in steps if s == 7) > 0.9 * len(steps), "the ADC codes follow QEMU's +7 ramp, tick by tick")
    bytes_per_frame = len(lc.encode_frame(0x43, 0, lc.encode_fields(lc.TELEMETRY, t[0])))
    print(f"telemetry frame: {bytes_per_frame} B on the wire; at 1 kHz {bytes_per_frame * 1000} B/s = "
          f"{100.0 * bytes_per_frame * 1000 / 92160:.1f} % of 921600 baud 8N1")
    check(bytes_per_frame <= 60, f"a telemetry frame is at most 60 B ({bytes_per_frame})")


def link_commands(a, b, boot):
    """A burst of 50 commands written at once: all acknowledged, in order."""
    kinds = ["disarm", "reset", "zero"]
    burst = bytearray()
    first = b.seq + 1
    sent = []
    for i in range(50):
        b.seq += 1
        cmd = lc.COMMANDS[kinds[i % 3]]
        sent.append((b.seq, cmd))
        burst += lc.request("CommandRequest", b.seq, command=cmd, arg=0)
    mark = len(b.messages)
    b.write(bytes(burst))
    last = b.wait(lambda n, m: n in ("CommandAck", "Nack") and m.get("request_sequence") == first + 49, 30, mark)
    acks = [(n, m) for n, m in b.messages[mark:] if n in ("CommandAck", "Nack")]
    check(last is not None and len(acks) == 50, f"50 answers to the burst of {len(burst)} B ({len(acks)})")
    check(all(n == "CommandAck" and m["status"] == 0 for n, m in acks), "every one a CommandAck, applied")
    check([(m["request_sequence"], m["command"]) for n, m in acks] == sent, "in the order sent, each its command")
    # QEMU's chardev hands the bytes over at the host's pace, so the burst
    # spreads over more ticks than on a wire; per tick the board applies at
    # most Application::kMaxRequestsPerTick (8).
    ticks = [m["tick"] for n, m in acks]
    per_tick = max((ticks.count(x) for x in set(ticks)), default=0)
    check(all(y >= x for x, y in zip(ticks, ticks[1:])) and per_tick <= 8,
          f"applied in tick order, at most 8 per tick (ticks {ticks[0] if ticks else None}..{ticks[-1] if ticks else None}, "
          f"{per_tick} at most in one)")
    c = b.ask("CountersRequest", ("Counters",))
    check(c is not None and c[0] == "Counters" and c[1]["commands_received"] == 50 and c[1]["commands_applied"] == 50
          and c[1]["rx_overruns"] == 0 and c[1]["crc_errors"] == 0,
          f"the board counted 50 commands received and applied, no byte lost ({c[1] if c else None})")


# The laws of controller.law (id 32) and the flat-output tracking of
# reference.* (ids 37-45) whose tick cost the cost test measures, each set
# through the link while idle (docs/controllers.md, docs/performance.md):
# (label, [(id, value)], limit in instructions). Tracking a sinusoid in its
# fade-in (0.5 rad, 0.5 Hz, a 600 s ramp, from the arming tick: every re-arm
# starts it again) runs the reference's most expensive path every tick: sin,
# cos, the fade's polynomial and the product rule. It is held to 1.25 % of the
# period (2100), an open item against the 1 % budget (docs/performance.md).
SINUSOID = [(37, 2.0), (38, 0.0), (42, 0.5), (43, 0.5), (44, 600.0)]
TRACKING_LIMIT_INSNS = 1.25 * TICK_BUDGET_INSNS
LAW_VARIANTS = [
    ("pole_placement", [(32, 1.0)], TICK_BUDGET_INSNS),
    ("lqr", [(32, 2.0)], TICK_BUDGET_INSNS),
    ("linearizing tracking a sinusoid", [(32, 0.0)] + SINUSOID, TRACKING_LIMIT_INSNS),
    ("lqr tracking a sinusoid", [(32, 2.0)], TRACKING_LIMIT_INSNS),
]


def balancing_ticks(b, count, seconds):
    """Re-arms the emulator image (window open) until `count` balancing ticks
    are logged or `seconds` pass; every Telemetry logged meanwhile."""
    mark = len(b.messages)
    end = time.time() + seconds
    while time.time() < end and sum(1 for n, m in b.messages[mark:] if n == "Telemetry" and m["mode"] == 1) < count:
        b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["reset"], arg=0)
        b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["arm"], arg=0)
        b.wait(lambda n, m: n == "Telemetry" and m["mode"] != 1, 2, len(b.messages))
    return [m for n, m in b.messages[mark:] if n == "Telemetry"]


def set_params(b, pairs):
    """ParamSetRequests of at most 4 values each; True when every one is taken."""
    ok = True
    for i in range(0, len(pairs), 4):
        chunk = pairs[i:i + 4]
        ack = b.ask("ParamSetRequest", ("ParamSetAck",),
                    values=[{"id": pid, "name": "", "value": v} for pid, v in chunk])
        ok = ok and ack is not None and ack[0] == "ParamSetAck" and ack[1]["count"] == len(chunk)
        if not ok:
            print(f"refused: {chunk}: {ack}")
    return ok


def cmd_cost(a):
    """The tick's cost with telemetry on, in instructions under -icount.

    Under -icount shift=S every instruction advances virtual time by 2^S ns;
    QEMU's SysTick counts that time at the netduinoplus2's 168 MHz. Two
    measurements: the emulator image's own Telemetry::tick_cycles (the
    interrupt up to the link's tick_end()) while the test arms it through the
    link, for the default law and then for each law and tracking variant set
    through the link while idle (LAW_VARIANTS), and the fault-test image's end
    line, which times the whole interrupt (tick_end() included) with the
    default law armed at every tick."""
    counts_per_insn = 0.168 * (2 ** a.shift)
    b, boot = link_session(a)
    per_law = []
    try:
        if not check(boot is not None, "the emulator image boots"):
            return done()
        b.ask("ParamSetRequest", ("ParamSetAck",),
              values=[{"id": 8, "name": "", "value": 1.5}, {"id": 9, "name": "", "value": 20.0}])
        b.ask("LogControl", ("LogAck",), decimation=1)
        t = balancing_ticks(b, 2000, 25)
        for label, pairs, limit in LAW_VARIANTS:
            b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["disarm"], arg=0)
            b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["reset"], arg=0)
            if not check(set_params(b, pairs), f"{label}: set through the link while idle ({pairs})"):
                continue
            per_law.append((label, limit, balancing_ticks(b, 500, 8)))
    finally:
        b.close()
    law = [m["tick_cycles"] for m in t if m["mode"] == 1]
    if not check(len(law) > 100, f"balancing ticks logged ({len(law)} of {len(t)})"):
        return done()
    law_avg = sum(law) / len(law) / counts_per_insn
    law_max = max(law) / counts_per_insn
    all_max = max(m["tick_cycles"] for m in t) / counts_per_insn
    print(f"telemetry tick_cycles over {len(law)} balancing ticks: {law_avg:.0f} instructions on average, "
          f"{law_max:.0f} at most; any of {len(t)} ticks at most {all_max:.0f}")
    for label, limit, tl in per_law:
        c = [m["tick_cycles"] for m in tl if m["mode"] == 1]
        if not check(len(c) > 100, f"{label}: balancing ticks logged ({len(c)} of {len(tl)})"):
            continue
        worst = max(c) / counts_per_insn
        print(f"{label}: tick_cycles over {len(c)} balancing ticks: {sum(c) / len(c) / counts_per_insn:.0f} "
              f"instructions on average, {worst:.0f} at most")
        check(worst < limit, f"{label}: every balancing tick executes fewer than {limit:.0f} instructions ({worst:.0f})")
    status, fb = run_fault_image(a, None, telemetry=True, elf=a.fault_elf)
    logged = sum(1 for n, m in fb.messages if n == "Telemetry")
    check(logged > 500, f"the fault-test image logged its ticks ({logged} telemetry frames)")
    endl = [dict(kv.split("=", 1) for kv in l.split()[2:]) for l in fb.stderr if l.startswith("BW end ")]
    if check(status == 0 and len(endl) == 1, "the fault-test image (armed every tick) runs to its end line"):
        isr = int(endl[0]["isr_law_max_cycles"]) / counts_per_insn
        isr_all = int(endl[0]["isr_max_cycles"]) / counts_per_insn
        print(f"whole tick interrupt (tick_end included): {isr:.0f} instructions at most while balancing, "
              f"{isr_all:.0f} for any tick; limit 1.3 x 884 = {TICK_LIMIT_INSNS:.0f}; "
              f"budget 1 % of 1 ms at 168 MHz = {TICK_BUDGET_INSNS:.0f} cycles")
        check(isr <= TICK_LIMIT_INSNS and isr_all <= TICK_LIMIT_INSNS,
              f"the whole tick, telemetry on, within 1.3 x 884 = {TICK_LIMIT_INSNS:.0f} instructions ({isr_all:.0f})")
    # The Cortex-M4 issues at most one instruction per cycle, so a tick of more
    # instructions than the budget has cycles certainly exceeds it.
    check(law_max < TICK_BUDGET_INSNS and all_max < TICK_BUDGET_INSNS,
          f"every logged tick executes fewer than {TICK_BUDGET_INSNS:.0f} instructions ({all_max:.0f})")
    return done()


def cmd_board(a):
    """The board image under QEMU: idle until commanded; the link's commands
    reach the loop; the real flash driver finds no flash interface."""
    b, boot = link_session(a)
    try:
        if not check(boot is not None, "the board image announces itself: Hello at boot"):
            return done()
        check_hello(boot[1], "ballwheel_stm32f4", waived=False)
        # QEMU's flash reads 0 in the parameter sectors: no valid slot.
        check(boot[1]["param_source"] == 0 and boot[1]["param_load_detail"] == 0,
              "parameters: the defaults (no valid slot in sectors 10 and 11)")
        b.ask("LogControl", ("LogAck",), decimation=10)
        first = b.telemetry(5, 20)
        check(len(first) == 5 and all(m["mode"] == 0 and m["dac_code"] == ZERO_VOLT_DAC_CODE
                                      and m["commanded_v"] == 0.0 for m in first),
              "the board image starts idle: DAC at the 0 V code")
        check(all(m["arm"] == 0 for m in first), "no arm result before the first arm")
        # The board image's ADC is started by TIM2's compare event, which QEMU
        # does not model: the data register reads 0 (hw/adc/stm32f2xx_adc.c
        # returns a value only with SWSTART set), theta1 = -1.08 rad, outside
        # the arming window (|theta1| <= 0.15 rad).
        theta1 = (0 - ADC_ZERO_V / ADC_VOLTS_PER_CODE) * ADC_VOLTS_PER_CODE * BALL_RAD_PER_ADC_V
        check(all(m["adc_code"] == 0 and close(m["theta1_rad"], theta1) for m in first),
              f"ADC code 0 under QEMU: theta1 = {theta1:.3f} rad")
        # The board image on QEMU's 16 MHz HSI: not the planned clock, so the
        # loop refuses to arm before it looks at the sensor (whose code 0 would
        # be outside the window too).
        ack = b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["arm"], arg=0)
        check(ack is not None and ack[0] == "CommandAck" and lc.ARM.get(ack[1]["arm"]) == "refused_clock",
              f"arm reaches the loop, which refuses: not the planned clock ({ack})")
        after = b.telemetry(3, 20)
        check(len(after) == 3 and all(m["mode"] == 0 and m["dac_code"] == ZERO_VOLT_DAC_CODE for m in after),
              "refused: still idle, 0 V")
        for c in ("disarm", "reset"):
            r = b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS[c], arg=0)
            check(r is not None and r[0] == "CommandAck" and r[1]["status"] == 0, f"{c} acknowledged")
        # The real driver against QEMU's missing flash interface: the erase
        # 'succeeds' (FLASH_SR reads 0), the bytes do not take (the sectors are
        # ROM to QEMU), the read-back catches it: a flash error, no crash.
        save = b.ask("ParamSaveRequest", ("ParamSaveAck",), timeout=30)
        check(save is not None and save[0] == "Nack" and lc.NACK_REASONS.get(save[1]["reason"]) == "flash_error",
              f"params save: refused with flash_error, since QEMU has no flash interface ({save})")
        h = b.hello()
        check(h is not None and h[1]["uptime_ticks"] > boot[1]["uptime_ticks"], "the board carries on")
    finally:
        b.close()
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
    """The fault-test image with one fault: two boots, each announced by a
    Hello; the second carries the first's fault record. Returns the record."""
    b = Board(a, a.elf, arg=kind, extra=extra)
    try:
        status = b.exit_status(a.timeout)
    finally:
        b.close()  # every frame and line QEMU wrote is in b.messages and b.stderr from here
    err = "\n".join(b.stderr)
    check(status == 0, "QEMU exits with status 0: the fault reset the machine and the next boot ran to its end")
    check("Lockup" not in err and "fatal" not in err, "no CPU lockup, no QEMU fatal error")
    boots = [m for n, m in b.messages if n == "Hello"]
    check(len(boots) == 2, f"two boots, two Hellos: the fault's reset in between ({len(boots)})")
    if len(boots) != 2:
        return None
    check(not boots[0]["fault_valid"], "first boot: no fault recorded")
    check(len([l for l in b.stderr if l.startswith("BW end ")]) == 1, "the second boot runs to its end (no second fault)")
    rec = {k[len("fault_"):]: v for k, v in boots[1].items() if k.startswith("fault_")}
    check(rec["valid"], "the second boot's Hello carries the fault record")
    check(rec["flags"] & 1 == 1, "the record says the handler got past its motor-off stores (flags bit 0)")
    return rec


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
    exc, cfsr = r.get("exception", 0), r.get("cfsr", 0)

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


def run_fault_image(a, arg, telemetry=False, elf=None):
    """The fault-test image with `arg`, to its exit; optionally with telemetry at every tick."""
    b = Board(a, elf or a.elf, arg=arg)
    try:
        if telemetry:
            b.wait(lambda n, m: n == "Hello", 20)
            b.send("LogControl", decimation=1)
        status = b.exit_status(a.timeout)
    finally:
        b.close()  # all of QEMU's output read
    return status, b


def cmd_stall(a):
    status, b = run_fault_image(a, "main_stall")
    check(status == 0, "QEMU exits with status 0")
    stalls = [dict(kv.split("=", 1) for kv in l.split()[2:]) for l in b.stderr if l.startswith("BW stall ")]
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
    status, b = run_fault_image(a, "board_adc_trigger", telemetry=True)
    check(status == 0, "QEMU exits with status 0")
    t = [m for n, m in b.messages if n == "Telemetry"]
    if not check(len(t) > 100, f"telemetry from the run ({len(t)} frames)"):
        return done()
    # QEMU's ADC ignores EXTEN/EXTSEL and the timer has no compare event: no
    # conversion ever completes, so every tick's sample is stale; the loop,
    # armed by the fault-test image at every tick, faults sensor_timeout in
    # that tick, and the law never runs; the next tick resets and re-arms.
    check(all(lc.MODES[m["mode"]] == "fault" and lc.FAULTS.get(m["fault"]) == "sensor_timeout" for m in t),
          "every tick: fault=sensor_timeout")
    check(all(m["law_v"] == 0.0 and m["commanded_v"] == 0.0 and m["dac_code"] == ZERO_VOLT_DAC_CODE for m in t),
          "the law never runs: 0 V at the DAC")
    endl = [dict(kv.split("=", 1) for kv in l.split()[2:]) for l in b.stderr if l.startswith("BW end ")]
    check(len(endl) == 1 and int(endl[0]["ticks"]) - 1 <= int(endl[0]["stale_samples"]) <= int(endl[0]["ticks"]),
          f"one stale sample per tick, counted by the HAL ({endl})")
    return done()


# ------------------------------------------------ the interrupts' worst case
# docs/performance.md "Interrupts" is generated from here (--write-doc) and
# checked against each run: the board's interrupts, their priorities, the
# worst instruction counts measured under QEMU -icount (the image's own
# maxima in Counters) or counted in the disassembly, a bound on cycles per
# instruction on silicon, the worst response time and its margin against the
# deadline. A margin below zero fails the test.
CORE_HZ = 168e6                 # the planned SYSCLK (board_stm32f4.hpp)
CPI_BOUND = 3.0                 # cycles per instruction on the STM32F405/407 from flash (the doc says why)
ENTRY_CYCLES = 50               # exception entry and return, FPU lazy stacking and the vector fetch included
BYTE_TIME_US = 10 / 921600 * 1e6  # one byte of the link at 921600 baud, 8N1 (10 bit times)
TICK_PERIOD_US = 1000.0
PRIORITIES = {"fault": 0, "usart": 1, "tick": 2}  # NVIC priority numbers (board_stm32f4.hpp, power.cpp)
DOC_BEGIN = "<!-- generated: interrupts (tests/target/target_test.py timing; ctest -R target.interrupt_timing) -->"
DOC_END = "<!-- end: interrupts -->"
DOC_TOLERANCE = 0.10            # a run may measure up to 10 % more than the doc says before it must be regenerated


def us(cycles):
    return cycles / CORE_HZ * 1e6


def masked_stretch(a, elf):
    """main()'s stretch with interrupts masked: the longest path in
    instructions from its `cpsid i` to a `cpsie i`, following its branches;
    no call, no loop (else it is not bounded by a count)."""
    body = disassembly(a, elf, "main")
    index = {addr: i for i, (addr, _, _) in enumerate(body)}
    starts = [i for i, (_, m, ops) in enumerate(body) if m == "cpsid" and ops.startswith("i")]
    if not check(len(starts) == 1, f"main() masks interrupts in one place ({len(starts)})"):
        return None
    branch = re.compile(r"b(eq|ne|cs|cc|hs|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le)?(\.n|\.w)?|cbn?z")
    problems = []
    memo = {}

    def longest(i, path):
        if i in memo:
            return memo[i]
        if i in path or i >= len(body):
            problems.append(f"a loop or a fall out of main at {body[min(i, len(body) - 1)][0]:x}")
            return 0
        addr, m, ops = body[i]
        if m == "cpsie" and ops.startswith("i"):
            memo[i] = 1
            return 1
        if re.fullmatch(r"blx?(\.w)?|svc|bx|pop|ldm.*", m) or "pc" in ops.split(",")[0]:
            problems.append(f"{m} {ops} at {addr:x}")
            return 0
        succ = []
        if branch.fullmatch(m):
            t = re.search(r"\b([0-9a-f]{6,8})\b", ops)
            if t is None or int(t.group(1), 16) not in index:
                problems.append(f"a branch out of main at {addr:x}")
                return 0
            succ.append(index[int(t.group(1), 16)])
            if m not in ("b", "b.n", "b.w"):
                succ.append(i + 1)  # conditional: also falls through
        else:
            succ.append(i + 1)
        n = 1 + max(longest(j, path | {i}) for j in succ)
        memo[i] = n
        return n

    n = longest(starts[0], frozenset())
    check(not problems, f"the masked stretch is bounded: straight-line branches to its cpsie, no call ({problems[:3]})")
    return n if not problems else None


def fault_stop_instructions(a, elf):
    """The fault path's instructions from its entry to its second (motor-off) store."""
    body = disassembly(a, elf, "ballwheel_fault_entry")
    stores = [i for i, (_, m, _) in enumerate(body) if m.startswith("str")]
    return stores[1] + 1 if len(stores) >= 2 else None


def timing_rows(counts):
    """The table's rows from the worst instruction counts: dicts of the columns."""
    u, t, m, f = counts["usart"], counts["tick"], counts["masked"], counts["fault"]
    rows = []
    r_fault = us(ENTRY_CYCLES + f * CPI_BOUND)
    rows.append(("PVD and the faults (the fault path, to its motor-off stores)", PRIORITIES["fault"], f,
                 "disassembly of `ballwheel_fault_entry` (straight-line)", r_fault, TICK_PERIOD_US,
                 "the tick period: the motor off before the loop would command it again"))
    # USART1: a byte completes; before its entry reads DR, at worst its own
    # previous entry or main()'s masked stretch runs to its end.
    r_usart = us(ENTRY_CYCLES + (max(u, m) + u) * CPI_BOUND)
    rows.append(("USART1 (receive and transmit, one entry)", PRIORITIES["usart"], u,
                 "`Counters::uart_isr_max_cycles` under -icount", r_usart, BYTE_TIME_US,
                 "one byte time at 921600 baud: the next byte overwrites DR (ORE)"))
    # TIM2: its own worst, plus USART1's entries meanwhile (one receive and one
    # transmit per byte time), to the fixed point.
    own = ENTRY_CYCLES + t * CPI_BOUND
    r = own
    for _ in range(50):
        n = 2 * math.ceil(us(r) / BYTE_TIME_US)
        nxt = own + n * (ENTRY_CYCLES + u * CPI_BOUND)
        if nxt == r:
            break
        r = nxt
    rows.append(("TIM2 (the 1 kHz tick: tracking law, 8 requests, telemetry)", PRIORITIES["tick"], t,
                 "`Counters::tick_isr_max_cycles` under -icount (its own: USART1's preemption taken out)", us(r),
                 TICK_PERIOD_US, "the period: the next update (an overrun)"))
    return rows, m


def timing_doc(counts):
    rows, m = timing_rows(counts)
    lines = [DOC_BEGIN,
             f"Assumed on silicon: {CPI_BOUND:g} cycles per instruction at most, {ENTRY_CYCLES} cycles per "
             f"exception entry and return, a {CORE_HZ / 1e6:g} MHz core.",
             "",
             "| interrupt | priority | worst instructions | measured by | worst response | deadline | margin |",
             "|---|---|---|---|---|---|---|"]
    for name, prio, insns, how, resp, deadline, why in rows:
        lines.append(f"| {name} | {prio} | {insns} | {how} | {resp:.2f} us | {deadline:.2f} us ({why}) | "
                     f"{100.0 * (deadline - resp) / deadline:.0f} % |")
    lines += ["",
              f"Longest stretch with interrupts masked outside a parameter save: main()'s idle check, {m} "
              "instructions (the longest path in the disassembly of `main` from `cpsid i` to `cpsie i`).",
              DOC_END]
    return "\n".join(lines)


def doc_counts(text):
    """The counts a generated block was made from, or None."""
    if DOC_BEGIN not in text or DOC_END not in text:
        return None
    block = text.split(DOC_BEGIN)[1].split(DOC_END)[0]
    cells = [l.split("|") for l in block.splitlines() if l.startswith("| ") and "interrupt |" not in l]
    m = re.search(r"idle check, (\d+) instructions", block)
    if len(cells) != 3 or m is None:
        return None
    return {"fault": int(cells[0][3]), "usart": int(cells[1][3]), "tick": int(cells[2][3]), "masked": int(m.group(1))}


def cmd_timing(a):
    """A burst of 200 commands and parameter reads while the emulator image
    balances with the tracking law, telemetry at every tick: every request
    answered in order, every tick logged, none beyond its budget; then the
    interrupts' worst case from the image's own maxima (docs/performance.md)."""
    counts_per_insn = 0.168 * (2 ** a.shift)
    static = {"masked": masked_stretch(a, a.elf), "fault": fault_stop_instructions(a, a.elf)}
    check(static["fault"] is not None, f"the fault path's stores counted ({static['fault']})")
    b, boot = link_session(a)
    try:
        if not check(boot is not None, "the emulator image boots"):
            return done()
        check(set_params(b, [(8, 1.5), (9, 20.0), (32, 0.0)] + SINUSOID),
              "the arming window opened and the linearizing law tracking a sinusoid, set through the link")
        b.ask("LogControl", ("LogAck",), decimation=1)
        # QEMU's sensor is a ramp (+3.7 rad/s): start the burst balancing with
        # most of the ramp's in-range stretch ahead (theta1 below -0.4 rad,
        # rising; the loop faults beyond 0.9 rad), so that it balances through
        # most of the burst.
        for _ in range(200):
            b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["reset"], arg=0)
            b.ask("CommandRequest", ("CommandAck",), command=lc.COMMANDS["arm"], arg=0)
            if b.wait(lambda n, m: n == "Telemetry" and m["mode"] == 1 and m["theta1_rad"] < -0.4, 2,
                      len(b.messages)):
                break
        # The burst: parameter reads, and reset + arm (which keep the image
        # balancing when QEMU's sensor ramp makes it fault), written at once.
        burst, sent = bytearray(), []
        for i in range(200):
            b.seq = (b.seq + 1) & 0xFFFF
            if i % 2 == 0:
                pid = 1 + (i // 2) % 45
                burst += lc.request("ParamGetRequest", b.seq, id=pid, name="")
                sent.append((b.seq, "ParamInfo", pid))
            else:
                cmd = lc.COMMANDS["reset" if i % 4 == 1 else "arm"]
                burst += lc.request("CommandRequest", b.seq, command=cmd, arg=0)
                sent.append((b.seq, "CommandAck", cmd))
        mark = len(b.messages)
        b.write(bytes(burst))
        seqs = {s for s, _, _ in sent}
        last = b.wait(lambda n, m: n in ("ParamInfo", "CommandAck", "Nack") and m.get("request_sequence") == sent[-1][0],
                      60, mark)
        answers = [(n, m) for n, m in b.messages[mark:] if n in ("ParamInfo", "CommandAck", "Nack")
                   and m.get("request_sequence") in seqs]
        check(last is not None and len(answers) == 200, f"200 answers to the burst of {len(burst)} B ({len(answers)})")
        got = [(m["request_sequence"], n) for n, m in answers]
        want = [(s, k) for s, k, _ in sent]
        bad = [(i, g, w) for i, (g, w) in enumerate(zip(got, want)) if g != w]
        check(got == want, f"in the order sent, each of its kind, no Nack ({bad[:3]})")
        check(all((m["id"] if n == "ParamInfo" else m["command"]) == x for (n, m), (_, _, x) in zip(answers, sent)),
              "each answer the request's own (the parameter read, the command applied)")
        end = len(b.messages)
        c = b.ask("CountersRequest", ("Counters",))
    finally:
        b.close()
    t = [m for n, m in b.messages[mark:end] if n == "Telemetry"]
    if not check(len(t) > 10, f"telemetry during the burst ({len(t)} ticks)"):
        return done()
    frames = [m["_sequence"] for _, m in b.messages[mark:end]]
    check(all(y["tick"] - x["tick"] == 1 for x, y in zip(t, t[1:])) and
          all((y - x) & 0xFFFF == 1 for x, y in zip(frames, frames[1:])),
          f"every tick of the burst's {len(t)} logged, every frame from the board in sequence: none lost")
    balancing = sum(1 for m in t if m["mode"] == 1)
    check(balancing > len(t) // 2, f"the image balanced through it, tracking ({balancing} of {len(t)} ticks)")
    # A tick is late when it does not end within its period. Under QEMU the
    # period is not the board's: each tick's own cost is held to the period
    # at the analysis' bound on silicon (cycles per instruction, the entry).
    worst_tick = max(m["tick_cycles"] for m in t) / counts_per_insn
    deadline_insns = (TICK_PERIOD_US * CORE_HZ * 1e-6 - ENTRY_CYCLES) / CPI_BOUND
    check(worst_tick < deadline_insns,
          f"no late tick: each ends within its period at {CPI_BOUND:g} cycles per instruction "
          f"(the worst {worst_tick:.0f} instructions to its telemetry, {deadline_insns:.0f} would fill the period)")
    if not check(c is not None and c[0] == "Counters", "the board's counters after the burst"):
        return done()
    k = c[1]
    check(k["rx_overruns"] == 0 and k["telemetry_dropped"] == 0 and k["crc_errors"] == 0,
          f"no received byte lost, no telemetry dropped, no corrupt frame ({k})")
    counts = dict(static, usart=round(k["uart_isr_max_cycles"] / counts_per_insn),
                  tick=round(k["tick_isr_max_cycles"] / counts_per_insn))
    check(counts["usart"] > 0 and counts["tick"] > 0, f"the image measured its interrupts ({counts})")
    if None in counts.values():
        return done()
    rows, _ = timing_rows(counts)
    for name, _, insns, _, resp, deadline, _ in rows:
        print(f"{name}: {insns} instructions, worst response {resp:.2f} us against {deadline:.2f} us")
        check(resp < deadline, f"{name}: a positive margin ({100 * (deadline - resp) / deadline:.0f} %)")
    path = os.path.join(a.source, "docs", "performance.md")
    text = open(path, encoding="utf-8").read()
    if a.write_doc:
        # The worst of this run and the documented one (the burst lands on the
        # ticks a little differently each run): run it a few times. To lower a
        # count after a change made it smaller, delete the block's rows first.
        before = doc_counts(text) or {}
        new = timing_doc({k: max(v, before.get(k, 0)) for k, v in counts.items()})
        text = text.split(DOC_BEGIN)[0] + new + text.split(DOC_END)[1] if DOC_BEGIN in text else text
        open(path, "w", encoding="utf-8").write(text)
        print(f"wrote the table into {path}")
    documented = doc_counts(text)
    if check(documented is not None, "docs/performance.md has the generated table"):
        check(timing_doc(documented) in text, "the table is what its counts generate (not edited by hand)")
        for key in counts:
            check(counts[key] <= documented[key] * (1 + DOC_TOLERANCE),
                  f"{key}: measured {counts[key]} within {100 * DOC_TOLERANCE:.0f} % of the documented "
                  f"{documented[key]} (else regenerate: target_test.py timing ... --write-doc)")
        doc_rows, _ = timing_rows(documented)
        check(all(resp < deadline for _, _, _, _, resp, deadline, _ in doc_rows), "and its margins positive")
    return done()


def cmd_supply(a):
    """The fault-test image with the PVD's output reported set from boot
    (QEMU models no PWR): one boot, its Hello says so, the loop (which the
    image arms at every tick, window open) refuses every arm with its own
    reason, 0 V, amplifier off; no fault path, no reset."""
    status, b = run_fault_image(a, "supply_low_at_boot", telemetry=True)
    check(status == 0, "QEMU exits with status 0: the image ran to its end")
    boots = [m for n, m in b.messages if n == "Hello"]
    check(len(boots) == 1, f"one boot, one Hello: the low supply at boot is not the fault path ({len(boots)})")
    if boots:
        check(boots[0]["board_flags"] & lc.BOARD_SUPPLY_LOW_AT_BOOT != 0, "Hello: the supply was low at boot")
        check(not boots[0]["fault_valid"], "no fault record")
    t = [m for n, m in b.messages if n == "Telemetry"]
    if not check(len(t) > 100, f"telemetry from the run ({len(t)} frames)"):
        return done()
    check(all(lc.ARM.get(m["arm"]) == "refused_supply_low" for m in t[1:]),
          f"every tick: the arm refused, refused_supply_low ({sorted({lc.ARM.get(m['arm']) for m in t[1:]})})")
    check(all(lc.MODES[m["mode"]] == "idle" and m["dac_code"] == ZERO_VOLT_DAC_CODE and m["commanded_v"] == 0.0
              and m["law_v"] == 0.0 for m in t),
          "never balancing: idle at the 0 V DAC code, the law never evaluated")
    endl = [l for l in b.stderr if l.startswith("BW end ")]
    check(len(endl) == 1, "the image reaches its end line")
    return done()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["build", "no-double", "double-canary", "malloc-canary",
                                        "link", "cost", "board", "fault", "stall", "adc-trigger", "supply",
                                        "timing"])
    ap.add_argument("--check", choices=["hello", "params", "telemetry", "commands"], default="hello")
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--fault-elf")
    ap.add_argument("--kind")
    ap.add_argument("--work-dir")
    ap.add_argument("--source")
    ap.add_argument("--image-dir")
    ap.add_argument("--cmake", default="cmake")
    ap.add_argument("--report")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    ap.add_argument("--qemu", default="qemu-system-arm")
    ap.add_argument("--elf")
    ap.add_argument("--shift", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=60)
    ap.add_argument("--write-doc", action="store_true", help="timing: write the table into docs/performance.md")
    a = ap.parse_args()
    if a.command in ("link", "cost", "board", "fault", "stall", "adc-trigger", "supply", "timing") and not (a.elf and os.path.isfile(a.elf)):
        print(f"error: --elf: no such image: {a.elf}", file=sys.stderr)
        return 2
    return {"build": cmd_build, "no-double": cmd_no_double, "double-canary": cmd_double_canary,
            "malloc-canary": cmd_malloc_canary, "link": cmd_link, "cost": cmd_cost,
            "board": cmd_board, "fault": cmd_fault, "stall": cmd_stall,
            "adc-trigger": cmd_adc_trigger, "supply": cmd_supply, "timing": cmd_timing}[a.command](a)


if __name__ == "__main__":
    sys.exit(main())

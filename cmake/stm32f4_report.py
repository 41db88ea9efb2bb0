#!/usr/bin/env python3
"""Post-link checks of an STM32F4 image (standard library only).

  stm32f4_report.py size --elf IMAGE.elf --objdump OBJDUMP --ci-root BUILD_DIR
      Prints flash and RAM use and the worst-case stack, and fails (exit 1) when
      the worst case does not fit the stack reserve (_stack_size of the linker
      script), when it cannot be bounded (recursion, a dynamic frame), or when
      anything allocating (malloc, free, _sbrk, ...) is linked.

  stm32f4_report.py no-double --elf IMAGE.elf --objdump OBJDUMP
      Fails (exit 1) if any double-precision helper of libgcc (__aeabi_dadd,
      __aeabi_f2d, __muldf3, ...) or double libm function (sin, cos, sqrt, ...)
      is linked into the image, naming each and its callers. On the Cortex-M4F
      (single-precision FPU) every double operation goes through those helpers,
      so none being linked means no double arithmetic anywhere in the image,
      the control step included.

Worst-case stack: frames come from the compiler (-fcallgraph-info=su, the same
numbers as -fstack-usage) for the project's code, and from the prologue in the
disassembly (push, vpush, sub sp) for library code compiled without it; calls
come from the disassembly of the linked image (bl, tail-call b). An indirect
call (blx rN) may reach any function whose address is stored in the image
(vtables, literal pools); the .init_array entries are reached only from the
start-up code, in thread mode before interrupts are enabled. Each exception
level that can preempt the one below adds its handler's depth and the 108-byte
exception frame with the FPU context (26 words + 1 alignment word, ARM DUI 0553
§2.3.7).

The fault path (every fault vector, the PVD and the unused vectors:
hal/stm32f4/fault.cpp) moves SP to a stack of its own before it uses any: on
the main stack it costs only the exception frame the core pushes, and its
depth, plus one more frame for a HardFault or NMI that preempts it there, must
fit _fault_stack_size. And no single frame may be larger than the MPU guard
below the main stack (_guard_size), so that an overflow cannot step over it.
"""

import argparse
import glob
import os
import re
import struct
import subprocess
import sys

# The image's flash: sectors 0-9; sectors 10 and 11 hold the parameters (stm32f405_407.ld).
FLASH = (0x0800_0000, 768 * 1024)
RAM = (0x2000_0000, 128 * 1024)
EXCEPTION_FRAME_BYTES = 108

# Preemption levels on the main stack, lowest first: thread mode, then the
# UART's interrupt (NVIC priority 2), then the tick interrupt (priority 1),
# which preempts it. See firmware/target/startup.cpp.
DEFAULT_LEVELS = [
    ["Reset_Handler"],
    ["USART1_IRQHandler"],
    ["TIM2_IRQHandler"],
]
# The fault path's entries: each runs on the fault stack (fault.cpp), the core
# having pushed one exception frame on the main stack when it entered.
FAULT_ENTRIES = ["Unexpected_Handler", "MemManage_Handler", "BusFault_Handler", "UsageFault_Handler",
                 "PVD_IRQHandler", "HardFault_Handler", "NMI_Handler"]

HEAP_SYMBOLS = {"malloc", "_malloc_r", "free", "_free_r", "calloc", "_calloc_r", "realloc",
                "_realloc_r", "_sbrk", "_sbrk_r", "__wrap_malloc", "_Znwj", "_Znaj"}

DOUBLE_HELPER = re.compile(
    r"^(__aeabi_(d[a-z0-9]+|f2d|i2d|ui2d|l2d|ul2d|cd[a-z0-9]+)"
    r"|__\w*df[0-9]?\w*"                       # __adddf3, __extendsfdf2, __fixdfsi, ...
    r"|__ieee754_\w*[^f]|__kernel_\w*[^f]"     # newlib's double kernels
    r"|sin|cos|tan|asin|acos|atan|atan2|sinh|cosh|tanh|exp|exp2|expm1|log|log2|log10|log1p"
    r"|pow|sqrt|cbrt|hypot|fmod|remainder|floor|ceil|round|lround|trunc|fabs|frexp|ldexp"
    r"|modf|scalbn|copysign|nan)$")


# ---------------------------------------------------------------- ELF reading
class Elf:
    def __init__(self, path):
        with open(path, "rb") as f:
            self.data = f.read()
        d = self.data
        if d[:4] != b"\x7fELF" or d[4] != 1 or d[5] != 1:
            sys.exit(f"{path}: not a 32-bit little-endian ELF file")
        (self.shoff,) = struct.unpack_from("<I", d, 0x20)
        self.shentsize, self.shnum, self.shstrndx = struct.unpack_from("<HHH", d, 0x2E)
        raw = [struct.unpack_from("<IIIIIIIIII", d, self.shoff + i * self.shentsize)
               for i in range(self.shnum)]
        names = raw[self.shstrndx]
        self.sections = []
        for (name, typ, flags, addr, off, size, link, info, align, entsize) in raw:
            self.sections.append({
                "name": self._str(names[4], name), "type": typ, "flags": flags, "addr": addr,
                "offset": off, "size": size, "link": link})
        self.symbols = []
        for s in self.sections:
            if s["type"] == 2:  # SHT_SYMTAB
                strtab = self.sections[s["link"]]["offset"]
                for i in range(s["size"] // 16):
                    name, value, size, info, other, shndx = struct.unpack_from(
                        "<IIIBBH", d, s["offset"] + 16 * i)
                    self.symbols.append({"name": self._str(strtab, name), "value": value,
                                         "size": size, "type": info & 0xF, "bind": info >> 4,
                                         "shndx": shndx})

    def _str(self, base, off):
        end = self.data.index(b"\0", base + off)
        return self.data[base + off:end].decode()

    def section(self, name):
        for s in self.sections:
            if s["name"] == name:
                return s
        return None

    def words(self, section):
        """(address, 32-bit word) for every aligned word of a section with contents."""
        if section is None or section["type"] == 8:  # SHT_NOBITS
            return []
        off, addr = section["offset"], section["addr"]
        return [(addr + i, struct.unpack_from("<I", self.data, off + i)[0])
                for i in range(0, section["size"] - 3, 4)]

    def functions(self):
        return {s["name"]: s for s in self.symbols if s["type"] == 2 and s["name"]}

    def symbol(self, name):
        for s in self.symbols:
            if s["name"] == name:
                return s
        return None


def demangle(names, cxxfilt):
    if not cxxfilt or not names:
        return {n: n for n in names}
    try:
        out = subprocess.run([cxxfilt], input="\n".join(names), capture_output=True, text=True,
                             check=True).stdout.splitlines()
        return dict(zip(names, out))
    except (OSError, subprocess.CalledProcessError):
        return {n: n for n in names}


# ------------------------------------------------------------- disassembly
INSN = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
TARGET = re.compile(r"^[0-9a-f]+ <([^>+]+)>")
REGLIST = re.compile(r"\{([^}]*)\}")


def reglist_bytes(text, fp):
    m = REGLIST.search(text)
    if not m:
        return 0
    total = 0
    for part in m.group(1).split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            n = int(b.strip()[1:]) - int(a.strip()[1:]) + 1
            reg = a.strip()[0]
        else:
            n, reg = 1, part[0]
        total += n * (8 if reg == "d" else 4)
    return total


def disassemble(objdump, elf_path):
    """name -> {"frame": bytes from the prologue, "dynamic": bool, "calls": set, "indirect": bool}."""
    out = subprocess.run([objdump, "-d", "--no-show-raw-insn", elf_path], capture_output=True,
                         text=True, check=True).stdout
    funcs = {}
    cur = None
    for line in out.splitlines():
        m = FUNC.match(line)
        if m:
            cur = {"frame": 0, "dynamic": False, "calls": set(), "indirect": False}
            funcs[m.group(2)] = cur
            continue
        if cur is None:
            continue
        m = INSN.match(line)
        if not m:
            continue
        mnem, ops = m.group(2), m.group(3)
        if mnem.startswith(".") or mnem.startswith("<"):
            continue  # .word etc.
        if mnem in ("push", "push.w") or (mnem.startswith("stmdb") and ops.startswith("sp!")):
            cur["frame"] += reglist_bytes(ops, False)
        elif mnem == "vpush" or (mnem.startswith("vstmdb") and ops.startswith("sp!")):
            cur["frame"] += reglist_bytes(ops, True)
        elif re.match(r"^subw?(\.w)?$", mnem) and re.match(r"^sp,\s*(sp,\s*)?#", ops):
            cur["frame"] += int(ops.split("#")[1].split()[0], 0)
        elif re.match(r"^(sub|mov|add)", mnem) and re.match(r"^sp,\s*(sp,\s*)?r\d", ops):
            cur["dynamic"] = True
        elif mnem.startswith("str") and re.search(r"\[sp,\s*#-(\d+)\]!", ops):
            cur["frame"] += int(re.search(r"\[sp,\s*#-(\d+)\]!", ops).group(1))
        elif mnem.startswith("blx") and re.match(r"^r\d+|^ip|^lr", ops):
            cur["indirect"] = True
        elif mnem.startswith("bx") and not ops.startswith("lr"):
            cur["indirect"] = True  # tail call through a register
        elif mnem.startswith("bl") or mnem.startswith("b"):
            t = TARGET.match(ops)
            if t and "+" not in ops.split("<")[1]:
                cur["calls"].add(t.group(1))
    for name, f in funcs.items():
        f["calls"].discard(name)
        # A linker long-branch veneer (a BL from flash to a function in RAM,
        # .ramfunc) jumps to its function: count that function's frame.
        m = re.match(r"^__(.+)_veneer$", name)
        if m:
            f["calls"].add(m.group(1))
    return funcs


# ---------------------------------------------------------- compiler frames
CI_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*\\n(\d+) bytes \(([^)]*)\)')


def compiler_frames(ci_root):
    frames = {}
    for path in glob.glob(os.path.join(ci_root, "**", "*.ci"), recursive=True):
        with open(path, encoding="utf-8", errors="replace") as f:
            for m in CI_NODE.finditer(f.read()):
                # Functions with internal linkage are titled "<file>:<name>".
                name, size, kind = m.group(1).rsplit(":", 1)[-1], int(m.group(2)), m.group(3)
                dynamic = "dynamic" in kind and "bounded" not in kind
                old = frames.get(name)
                if old is None or size > old[0]:
                    frames[name] = (size, dynamic)
    return frames


def short(name):
    """A demangled name without its parameter list (kept readable in one line)."""
    if name.endswith(")"):
        depth = 0
        for i in range(len(name) - 1, -1, -1):
            depth += {")": 1, "(": -1}.get(name[i], 0)
            if depth == 0:
                return name[:i]
    return name


# -------------------------------------------------------------------- size
def cmd_size(args):
    elf = Elf(args.elf)
    funcs = elf.functions()
    problems = []

    heap = sorted(n for n in funcs if n in HEAP_SYMBOLS)
    if heap:
        problems.append("allocating functions linked: " + ", ".join(heap) +
                        " (the image has no heap; see docs/porting.md)")

    ram_static = 0
    stack_reserve = 0
    fault_stack = 0
    guard = 0
    for s in elf.sections:
        if not (s["flags"] & 0x2):  # SHF_ALLOC
            continue
        in_ram = RAM[0] <= s["addr"] < RAM[0] + RAM[1]
        if s["name"] == ".stack":
            stack_reserve = s["size"]
        elif s["name"] == ".fault_stack":
            fault_stack = s["size"]
        elif s["name"] == ".stack_guard":
            guard = s["size"]
        elif in_ram:
            ram_static += s["size"]
    # Flash: from the vector table to the end of .data's load image (its
    # initial values are stored after the code), alignment gaps included.
    data = elf.section(".data")
    sidata = elf.symbol("_sidata")
    flash_end = max((s["addr"] + s["size"] for s in elf.sections
                     if s["flags"] & 0x2 and FLASH[0] <= s["addr"] < FLASH[0] + FLASH[1]),
                    default=FLASH[0])
    if data is not None and sidata is not None:
        flash_end = max(flash_end, sidata["value"] + data["size"])
    flash_bytes = flash_end - FLASH[0]

    dis = disassemble(args.objdump, args.elf)
    ci = compiler_frames(args.ci_root) if args.ci_root else {}

    # Functions whose address is stored in the image: possible indirect targets.
    starts = {f["value"] & ~1: n for n, f in funcs.items()}
    init_targets = set()
    stored = set()
    for sec in elf.sections:
        if not (sec["flags"] & 0x2) or sec["name"] == ".isr_vector":
            continue
        for _, w in elf.words(sec):
            if w & 1 and (w & ~1) in starts:
                (init_targets if sec["name"] in (".init_array", ".preinit_array") else stored).add(
                    starts[w & ~1])

    # Symbols sharing an address (a C1/C2 constructor pair, say) are one function.
    aliases = {}
    for n, f in funcs.items():
        aliases.setdefault(f["value"] & ~1, []).append(n)
    frame_src = {}

    def frame(name):
        for alias in aliases.get(funcs[name]["value"] & ~1, [name]) if name in funcs else [name]:
            if alias in ci:
                frame_src[name] = "compiler"
                return ci[alias]
        d = dis.get(name)
        frame_src[name] = "disassembly"
        if d is None:
            return (0, False)
        return (d["frame"], d["dynamic"])

    def depth(name, targets_for_indirect, memo, stack):
        if name in memo:
            return memo[name]
        if name in stack:
            raise RecursionError(" -> ".join(stack + [name]))
        size, dynamic = frame(name)
        if dynamic:
            raise ValueError(f"{name} has a dynamic stack frame")
        d = dis.get(name, {"calls": set(), "indirect": False})
        callees = set(c for c in d["calls"] if c in funcs)
        if d["indirect"]:
            callees |= targets_for_indirect
        best, path = 0, []
        for c in sorted(callees):
            cd, cp = depth(c, targets_for_indirect, memo, stack + [name])
            if cd > best:
                best, path = cd, cp
        memo[name] = (size + best, [name] + path)
        return memo[name]

    levels = DEFAULT_LEVELS
    total = 0
    breakdown = []
    try:
        for i, level in enumerate(levels):
            targets = stored | init_targets if i == 0 else stored
            memo = {}
            best, path = 0, []
            for root in level:
                if root in funcs:
                    d, p = depth(root, targets, memo, [])
                    if d > best:
                        best, path = d, p
            extra = 0 if i == 0 else EXCEPTION_FRAME_BYTES
            total += best + extra
            breakdown.append((level[0] if i else "thread", best, extra, path))
        # A fault preempting the deepest level pushes one frame on the main stack.
        total += EXCEPTION_FRAME_BYTES
        fault_best, fault_path = 0, []
        memo = {}
        for root in FAULT_ENTRIES:
            if root in funcs:
                d, p = depth(root, stored, memo, [])
                if d > fault_best:
                    fault_best, fault_path = d, p
        fault_total = fault_best + EXCEPTION_FRAME_BYTES
    except RecursionError as e:
        problems.append(f"recursion, the stack cannot be bounded: {e}")
    except ValueError as e:
        problems.append(str(e))

    name = os.path.basename(args.elf)
    print(f"-- {name}: flash {flash_bytes} B of {FLASH[1]} B ({100.0 * flash_bytes / FLASH[1]:.1f} %)")
    print(f"-- {name}: RAM   {ram_static} B static (.data .bss .noinit) + {stack_reserve} B stack "
          f"reserve + {fault_stack} B fault stack + {guard} B guard of {RAM[1]} B "
          f"({100.0 * (ram_static + stack_reserve + fault_stack + guard) / RAM[1]:.1f} %)")
    if breakdown:
        pretty = demangle(sorted({n for _, _, _, p in breakdown for n in p}), args.cxxfilt)
        pretty.update(demangle(sorted(set(fault_path) - set(pretty)), args.cxxfilt))
        print(f"-- {name}: stack worst case {total} B of {stack_reserve} B reserved "
              f"(thread mode + every preemption level + {EXCEPTION_FRAME_BYTES} B per exception frame, "
              f"one more for a fault's entry):")
        for label, d, extra, path in breakdown:
            chain = " > ".join(f"{short(pretty.get(n, n))} {frame(n)[0]}" for n in path)
            print(f"     {label:18s} {d:5d} B + {extra:3d} B frame   {chain}")
        chain = " > ".join(f"{short(pretty.get(n, n))} {frame(n)[0]}" for n in fault_path)
        print(f"-- {name}: fault stack worst case {fault_total} B of {fault_stack} B "
              f"({fault_best} B + {EXCEPTION_FRAME_BYTES} B for a HardFault or NMI on top):   {chain}")
        largest = max(((frame(n)[0], n) for n in funcs), default=(0, ""))
        print(f"-- {name}: largest single frame {largest[0]} B ({short(demangle([largest[1]], args.cxxfilt)[largest[1]])})"
              f", below the {guard} B stack guard")
        lib = sorted(n for n, s in frame_src.items() if s == "disassembly" and n in funcs)
        if lib:
            print(f"     frames from the disassembly (no compiler data): {', '.join(lib)}")
        if total > stack_reserve:
            problems.append(f"worst-case stack {total} B exceeds the {stack_reserve} B reserve "
                            "(_stack_size in firmware/target/stm32f405_407.ld)")
        if fault_total > fault_stack:
            problems.append(f"the fault path needs {fault_total} B, more than the {fault_stack} B fault stack "
                            "(_fault_stack_size in firmware/target/stm32f405_407.ld)")
        if largest[0] >= guard:
            problems.append(f"a frame of {largest[0]} B ({largest[1]}) could step over the {guard} B stack guard "
                            "(_guard_size in firmware/target/stm32f405_407.ld, and fault.cpp's MPU region)")
    if problems:
        for p in problems:
            print(f"error: {name}: {p}", file=sys.stderr)
        return 1
    print(f"-- {name}: no heap functions linked")
    return 0


# --------------------------------------------------------------- no-double
def cmd_no_double(args):
    elf = Elf(args.elf)
    funcs = elf.functions()
    found = sorted(n for n in funcs if DOUBLE_HELPER.match(n))
    name = os.path.basename(args.elf)
    if not found:
        print(f"-- {name}: no double-precision helper or double libm function linked "
              f"({len(funcs)} functions checked)")
        return 0
    dis = disassemble(args.objdump, args.elf)
    callers = {f: sorted(n for n, d in dis.items() if f in d["calls"]) for f in found}
    pretty = demangle(sorted({c for cs in callers.values() for c in cs}), args.cxxfilt)
    for f in found:
        who = ", ".join(pretty.get(c, c) for c in callers[f]) or "(no direct caller)"
        print(f"error: {name}: double-precision function linked: {f}, called from {who}",
              file=sys.stderr)
    return 1


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    for c in ("size", "no-double"):
        s = sub.add_parser(c)
        s.add_argument("--elf", required=True)
        s.add_argument("--objdump", required=True)
        s.add_argument("--cxxfilt", default=None)
        if c == "size":
            s.add_argument("--ci-root", default=None, help="directory searched for *.ci files")
    args = p.parse_args()
    if not os.path.isfile(args.elf):
        print(f"error: --elf: no such file: {args.elf}", file=sys.stderr)
        return 2
    return cmd_size(args) if args.cmd == "size" else cmd_no_double(args)


if __name__ == "__main__":
    sys.exit(main())

"""An independent decoder and encoder of the board's link (docs/link.md), for
the QEMU tests in target_test.py.

Written from docs/link.md's description of the frames (COBS, CRC-16/CCITT-FALSE,
little-endian fields, the messages' field order), not generated from the C++
headers, so that a wrong layout on either side shows as a test failure.

  frame on the wire:  COBS(body) 0x00
  body:               version u8 | id u8 | sequence u16 | payload | CRC-16 u16
"""

import struct

PROTOCOL_VERSION = 3
MAX_ENCODED = 258  # bytes before the 0x00 delimiter (docs/link.md: longest frame 259 B)


# ------------------------------------------------------------------ framing
def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


assert crc16_ccitt_false(b"123456789") == 0x29B1  # the catalogue's check value


def cobs_encode(data: bytes) -> bytes:
    out = bytearray()
    block = bytearray()
    for b in data:
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(b)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data: bytes):
    """The decoded bytes, or None if data is not valid COBS."""
    out = bytearray()
    i = 0
    while i < len(data):
        code = data[i]
        end = i + code
        if code == 0 or end > len(data):
            return None
        block = data[i + 1:end]
        if 0 in block:
            return None
        out += block
        i = end
        if code < 255 and i < len(data):
            out.append(0)
    return bytes(out)


def encode_frame(msg_id: int, sequence: int, payload: bytes, version: int = PROTOCOL_VERSION) -> bytes:
    body = struct.pack("<BBH", version, msg_id, sequence & 0xFFFF) + payload
    body += struct.pack("<H", crc16_ccitt_false(body))
    return cobs_encode(body) + b"\x00"


class Frame:
    def __init__(self, version, msg_id, sequence, payload):
        self.version, self.id, self.sequence, self.payload = version, msg_id, sequence, payload

    def __repr__(self):
        return f"Frame(v{self.version} id=0x{self.id:02x} seq={self.sequence} {len(self.payload)} B)"


class Deframer:
    """Splits a byte stream at 0x00 and checks each frame; counts what it rejects."""

    def __init__(self):
        self.buf = bytearray()
        self.bad = {"cobs": 0, "short": 0, "crc": 0, "oversized": 0}
        self.raw_bytes = 0

    def feed(self, data: bytes):
        frames = []
        self.raw_bytes += len(data)
        for b in data:
            if b != 0:
                self.buf.append(b)
                continue
            chunk, self.buf = bytes(self.buf), bytearray()
            if not chunk:
                continue  # an empty frame: a resynchronisation
            if len(chunk) > MAX_ENCODED:
                self.bad["oversized"] += 1
                continue
            body = cobs_decode(chunk)
            if body is None:
                self.bad["cobs"] += 1
                continue
            if len(body) < 6:
                self.bad["short"] += 1
                continue
            (crc,) = struct.unpack_from("<H", body, len(body) - 2)
            if crc != crc16_ccitt_false(body[:-2]):
                self.bad["crc"] += 1
                continue
            version, msg_id, seq = struct.unpack_from("<BBH", body, 0)
            frames.append(Frame(version, msg_id, seq, body[4:-2]))
        return frames


# ----------------------------------------------------------------- fields
# A field list is [(name, kind)], kind a struct code ("B", "H", "I", "f", "?")
# or ("text", capacity) or ("list", capacity, item_fields).
class DecodeError(Exception):
    pass


def decode_fields(fields, data: bytes, pos: int = 0):
    out = {}
    for name, kind in fields:
        if isinstance(kind, tuple) and kind[0] == "text":
            if pos >= len(data):
                raise DecodeError(f"{name}: past the end")
            n = data[pos]
            if n > kind[1] or pos + 1 + n > len(data):
                raise DecodeError(f"{name}: length {n}")
            out[name] = data[pos + 1:pos + 1 + n].decode("ascii", "replace")
            pos += 1 + n
        elif isinstance(kind, tuple) and kind[0] == "list":
            n = data[pos]
            if n > kind[1]:
                raise DecodeError(f"{name}: count {n}")
            items = []
            pos += 1
            for _ in range(n):
                item, pos = decode_fields(kind[2], data, pos)
                items.append(item)
            out[name] = items
        else:
            size = struct.calcsize("<" + kind)
            if pos + size > len(data):
                raise DecodeError(f"{name}: past the end")
            (v,) = struct.unpack_from("<" + kind, data, pos)
            if kind == "?" and data[pos] > 1:
                raise DecodeError(f"{name}: bool {data[pos]}")
            out[name] = v
            pos += size
    return out, pos


def encode_fields(fields, values: dict) -> bytes:
    out = bytearray()
    for name, kind in fields:
        v = values.get(name)
        if isinstance(kind, tuple) and kind[0] == "text":
            b = (v or "").encode("ascii")
            out.append(len(b))
            out += b
        elif isinstance(kind, tuple) and kind[0] == "list":
            items = v or []
            out.append(len(items))
            for item in items:
                out += encode_fields(kind[2], item)
        else:
            out += struct.pack("<" + kind, v if v is not None else 0)
    return bytes(out)


SELECTOR = [("id", "H"), ("name", ("text", 48))]
FAULT_RECORD = [("valid", "?"), ("exception", "B"), ("pc", "I"), ("lr", "I"), ("xpsr", "I"), ("cfsr", "I"),
                ("hfsr", "I"), ("mmfar", "I"), ("bfar", "I"), ("sp", "I"), ("exc_return", "I"), ("flags", "I")]
TELEMETRY = [("tick", "I"), ("mode", "B"), ("fault", "B"), ("arm", "B"), ("law_flags", "B"),
             ("encoder_count", "H"), ("adc_code", "H"), ("theta1_rad", "f"), ("theta2_rad", "f"),
             ("theta1_dot_rad_s", "f"), ("theta2_dot_rad_s", "f"), ("normal_force_n", "f"),
             ("normal_force_check_n", "f"), ("law_v", "f"), ("commanded_v", "f"), ("dac_code", "H"),
             ("skipped_periods", "H"), ("tick_cycles", "I")]

# id -> (name, fields)
REQUESTS = {
    "HelloRequest": (0x01, []),
    "CommandRequest": (0x02, [("command", "B"), ("arg", "H")]),
    "LogControl": (0x03, [("decimation", "H")]),
    "CountersRequest": (0x04, []),
    "ParamListRequest": (0x10, []),
    "ParamGetRequest": (0x11, SELECTOR),
    "ParamSetRequest": (0x12, [("values", ("list", 4, SELECTOR + [("value", "f")]))]),
    "ParamSaveRequest": (0x13, []),
    "ParamDefaultsRequest": (0x14, []),
    "PilStop": (0x22, []),
}
ANSWERS = {
    0x41: ("Hello", [("protocol_version", "B"), ("image_name", ("text", 32)), ("git_hash", ("text", 40)),
                     ("build_type", ("text", 16)), ("reset_cause", ("text", 16)), ("tick_period_us", "I"),
                     ("uptime_ticks", "I"), ("next_rx_sequence", "H"), ("param_count", "H"),
                     ("param_set_hash", "I"), ("param_source", "B"), ("param_generation", "I"),
                     ("param_load_detail", "B"), ("log_decimation", "H")] +
     [("fault_" + n, k) for n, k in FAULT_RECORD] +
     [("clock_source", "B"), ("core_clock_hz", "I"), ("tick_rate_millihz", "I"), ("uart_baud", "I"),
      ("board_flags", "B")]),
    0x42: ("CommandAck", [("request_sequence", "H"), ("command", "B"), ("status", "B"), ("tick", "I"), ("arm", "B")]),
    0x43: ("Telemetry", TELEMETRY),
    0x44: ("Counters", [(n, "I") for n in ("rx_bytes", "frames_ok", "cobs_errors", "too_short", "crc_errors",
                                          "oversized", "wrong_version", "unknown_message", "malformed",
                                          "replayed", "rx_overruns", "telemetry_dropped", "tx_frames",
                                          "commands_received", "commands_applied", "nacks",
                                          "tick_isr_max_cycles", "uart_isr_max_cycles")]),
    0x45: ("Nack", [("request_sequence", "H"), ("request_id", "B"), ("reason", "B"), ("param_id", "H"),
                    ("bound_kind", "B"), ("bound", "f")]),
    0x46: ("LogAck", [("request_sequence", "H"), ("decimation", "H"), ("tick", "I")]),
    0x50: ("ParamInfo", [("request_sequence", "H"), ("index", "H"), ("count", "H"), ("id", "H"), ("type", "B"),
                         ("value", "f"), ("minimum", "f"), ("maximum", "f"), ("default_value", "f"),
                         ("name", ("text", 48)), ("unit", ("text", 16))]),
    0x51: ("ParamSetAck", [("request_sequence", "H"), ("count", "B"), ("tick", "I"), ("param_set_hash", "I")]),
    0x52: ("ParamSaveAck", [("request_sequence", "H"), ("slot", "B"), ("generation", "I"), ("param_set_hash", "I")]),
    0x53: ("ParamListEnd", [("request_sequence", "H"), ("count", "H"), ("param_set_hash", "I")]),
    0x62: ("PilStopAck", [("request_sequence", "H"), ("ended", "B"), ("ticks", "I")]),
}

# Enumerations (docs/link.md; control_loop.hpp's stable numbers).
MODES = {0: "idle", 1: "balancing", 2: "fault"}
ARM = {0: "none", 1: "armed", 2: "refused_fault", 3: "refused_theta1", 4: "refused_rate",
       5: "refused_supply_low", 6: "refused_clock"}
FAULTS = {0: "none", 1: "normal_force_low", 2: "theta1_out_of_range", 3: "non_finite", 4: "law_outside_domain",
          5: "ball_sensor_rail", 6: "ball_sensor_jump", 7: "ball_sensor_frozen", 8: "encoder_jump",
          9: "tick_skipped", 10: "tick_overrun", 11: "saturation_too_long", 12: "sensor_timeout",
          13: "main_loop_stalled", 14: "link_timeout", 15: "link_corrupt", 16: "supply_low"}
COMMANDS = {"arm": 1, "disarm": 2, "reset": 3, "zero": 4, "start": 5}
NACK_REASONS = {1: "unknown_message", 2: "malformed", 3: "wrong_version", 4: "replayed", 5: "unknown_command",
                6: "unknown_parameter", 7: "below_minimum", 8: "above_maximum", 9: "not_finite",
                10: "not_integer", 11: "not_a_sign", 12: "unstable_gains", 13: "refused_balancing",
                14: "flash_error", 15: "bad_value", 16: "unstable_state_feedback",
                17: "infeasible_reference", 18: "no_session"}
# Hello::clock_source and Hello::board_flags bits.
CLOCK_SOURCES = {0: "unknown", 1: "hse_pll", 2: "hsi_pll", 3: "hsi"}
BOARD_CLOCK_PLANNED, BOARD_CLOCK_CHECK_WAIVED, BOARD_BAUD_OK, BOARD_SUPPLY_LOW_AT_BOOT = 1, 2, 4, 8


def request(_name: str, sequence: int, **values) -> bytes:
    msg_id, fields = REQUESTS[_name]
    return encode_frame(msg_id, sequence, encode_fields(fields, values))


def decode(frame: Frame):
    """(message name, dict of fields); the payload must be exactly the message."""
    if frame.id not in ANSWERS:
        raise DecodeError(f"unknown id 0x{frame.id:02x}")
    name, fields = ANSWERS[frame.id]
    values, end = decode_fields(fields, frame.payload)
    if end != len(frame.payload):
        raise DecodeError(f"{name}: {len(frame.payload) - end} bytes left over")
    values["_sequence"] = frame.sequence
    return name, values

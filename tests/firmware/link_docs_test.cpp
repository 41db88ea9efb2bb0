// docs/link.md's generated sections are the code's: the message table (ids and
// sizes from link/messages.hpp), the utilisation at the board's baud, and the
// parameter table (kParameterTable). On a difference the test prints the
// section as it must read (and writes it next to the test binary), so a change
// to a message or a row cannot leave the page behind. And Telemetry's bytes are
// where docs/link.md and the QEMU tests' Python decoder (tests/target/
// link_codec.py) say, each description parsed here, not restated.
#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/hal/board.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"

namespace {

namespace fw = ballwheel::firmware;
namespace link = ballwheel::link;

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The text between "<!-- generated: NAME" ... "-->\n" and "<!-- end: NAME -->".
std::string section(const std::string& doc, const std::string& name) {
  const std::size_t open = doc.find("<!-- generated: " + name);
  if (open == std::string::npos) return "(no section " + name + ")";
  const std::size_t start = doc.find("-->\n", open) + 4;
  const std::size_t end = doc.find("<!-- end: " + name + " -->", start);
  return end == std::string::npos ? "(unterminated)" : doc.substr(start, end - start);
}

void expect_section(const std::string& name, const std::string& expected) {
  const std::string doc = read_file(BALLWHEEL_LINK_DOC);
  const std::string actual = section(doc, name);
  if (actual != expected) {
    std::ofstream("link.md." + name + ".expected") << expected;
    ADD_FAILURE() << "docs/link.md's section '" << name << "' differs from the code; it must read:\n" << expected;
  }
}

std::string hex(std::uint8_t id) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02X", static_cast<unsigned>(id));
  return buf;
}

template <class M>
std::string row(const char* name, const char* meaning) {
  const std::size_t payload = link::max_payload_size<M>();
  return "| " + hex(static_cast<std::uint8_t>(M::kId)) + " | " + name + " | " + std::to_string(payload) + " | " +
         std::to_string(link::frame_size(payload)) + " | " + meaning + " |\n";
}

TEST(LinkDocs, TheMessageTableIsTheCodes) {
  std::string t = "| id | message | payload | frame | answered by / meaning |\n|---|---|---|---|---|\n";
  t += row<link::HelloRequest>("HelloRequest", "Hello");
  t += row<link::CommandRequest>("CommandRequest", "CommandAck, or Nack (unknown command, start's decimation > 1000)");
  t += row<link::LogControl>("LogControl", "LogAck, or Nack (decimation > 1000)");
  t += row<link::CountersRequest>("CountersRequest", "Counters");
  t += row<link::ParamListRequest>("ParamListRequest", "ParamInfo for every parameter in table order, then ParamListEnd");
  t += row<link::ParamGetRequest>("ParamGetRequest", "ParamInfo, or Nack (unknown parameter)");
  t += row<link::ParamSetRequest>("ParamSetRequest",
                                  "ParamSetAck, or Nack with the reason and the bound: 1..4 values, all or none");
  t += row<link::ParamSaveRequest>("ParamSaveRequest", "ParamSaveAck, or Nack (balancing, flash error)");
  t += row<link::ParamDefaultsRequest>("ParamDefaultsRequest", "ParamSetAck: every parameter to its default (in RAM)");
  t += row<link::PilSensor>("PilSensor",
                            "processor in the loop: the host's sensors for one tick -> PilActuator (docs/pil.md)");
  t += row<link::PilStart>("PilStart", "processor in the loop: a new session (clock, time-out, wheel reference, arm) -> PilStartAck, or Nack");
  t += row<link::PilStop>("PilStop", "processor in the loop: the session ends -> PilStopAck, after the answers to the frames before it");
  t += row<link::Hello>("Hello",
                        "the image, the parameters' source and hash, the next sequence number, the last fault, the clock "
                        "and the supply at boot");
  t += row<link::CommandAck>("CommandAck", "a command applied: the tick it was applied at, its status, an arm's result");
  t += row<link::Telemetry>("Telemetry", "one tick of the loop, every log-decimation-th tick");
  t += row<link::Counters>("Counters", "what the board counted on the link since boot, its interrupts' largest costs");
  t += row<link::Nack>("Nack", "a refused request: the reason, the parameter, the violated bound");
  t += row<link::LogAck>("LogAck", "the new decimation and the first tick logged at it");
  t += row<link::ParamInfo>("ParamInfo", "one parameter: id, type, value, minimum, maximum, default, name, unit");
  t += row<link::ParamSetAck>("ParamSetAck", "the values changed, the tick they reached the loop, the set's hash");
  t += row<link::ParamSaveAck>("ParamSaveAck", "the slot written, its generation, the set's hash");
  t += row<link::ParamListEnd>("ParamListEnd", "the end of a list: the count and the set's hash");
  t += row<link::PilActuator>("PilActuator", "processor in the loop: the tick's DAC code, amplifier enable, late frames, the board's frame work and telemetry");
  t += row<link::PilStartAck>("PilStartAck", "processor in the loop: the session's clock and time-out, the parameters' hash");
  t += row<link::PilStopAck>("PilStopAck", "processor in the loop: how the session ended (this stop, its time-out, none) and its ticks");
  expect_section("messages", t);
}

std::string percent(double part, double whole) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", 100.0 * part / whole);
  return buf;
}

TEST(LinkDocs, TheUtilisationIsTheCodes) {
  const std::uint32_t baud = ballwheel::hal::kHostLink.baud;
  const std::uint32_t bytes_per_s = ballwheel::hal::kHostLink.bytes_per_second();
  const std::size_t payload = link::max_payload_size<link::Telemetry>();
  const std::size_t frame = link::frame_size(payload);
  const std::size_t at_1khz = frame * 1000;
  const std::string t =
      "At " + std::to_string(baud) + " baud, 8N1 (10 bit times per byte): " + std::to_string(bytes_per_s) +
      " B/s. A Telemetry frame is " + std::to_string(frame) + " B (4 header + " + std::to_string(payload) +
      " payload + 2 CRC + 1 COBS + 1 delimiter); at 1 kHz (decimation 1) that is " + std::to_string(at_1khz) +
      " B/s, **" + percent(static_cast<double>(at_1khz), bytes_per_s) + "** of the link, which leaves " +
      std::to_string(bytes_per_s - at_1khz) + " B/s (" +
      percent(static_cast<double>(bytes_per_s - at_1khz), bytes_per_s) + ") for answers. At decimation 10: " +
      percent(static_cast<double>(at_1khz) / 10.0, bytes_per_s) + ".\n";
  expect_section("utilisation", t);
  EXPECT_LT(at_1khz, bytes_per_s * 7 / 10);  // well under 100 %: 30 % left at the full rate
}

std::string number(double v) {
  std::array<char, 64> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

TEST(LinkDocs, TheParameterTableIsTheCodes) {
  std::string t = "| id | name | unit | type | minimum | maximum | default | lives in LoopConfig |\n"
                  "|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : fw::kParameterTable<double>) {
    t += "| " + std::to_string(r.id) + " | `" + r.name + "` | " + r.unit + " | " + fw::to_string(r.type) + " | " +
         number(r.minimum) + " | " + number(r.maximum) + " | " + number(r.default_value()) + " | " + r.lives_in +
         " |\n";
  }
  expect_section("parameters", t);
}

// ------------------------------------------------------------ Telemetry's bytes

/// A field of a description written independently of messages.hpp: its name
/// and its wire type ("u8", "u16", "u32", "f32", "bool").
struct WireField {
  std::string name;
  std::string type;
};

std::size_t wire_size(const std::string& type) {
  return type == "u8" || type == "bool" ? 1 : type == "u16" ? 2 : type == "u32" || type == "f32" ? 4 : 0;
}

/// The text from `open` to the first `close` after it ("" if either is missing).
std::string between(const std::string& text, const std::string& open, const std::string& close) {
  const std::size_t from = text.find(open);
  const std::size_t to = from == std::string::npos ? from : text.find(close, from);
  return to == std::string::npos ? std::string() : text.substr(from, to - from);
}

/// The TELEMETRY list of tests/target/link_codec.py, the Python decoder the
/// QEMU tests read the board with: [("name", "struct code"), ...].
std::vector<WireField> python_telemetry_fields() {
  const std::string list = between(read_file(BALLWHEEL_LINK_CODEC), "\nTELEMETRY = [", "]");
  const std::regex item(R"re(\(\s*"([a-z0-9_]+)"\s*,\s*"([BHIf?])"\s*\))re");
  std::vector<WireField> out;
  for (auto it = std::sregex_iterator(list.begin(), list.end(), item); it != std::sregex_iterator(); ++it) {
    const char code = (*it)[2].str()[0];
    const std::string type = code == 'B' ? "u8" : code == 'H' ? "u16" : code == 'I' ? "u32" : code == 'f' ? "f32" : "bool";
    out.push_back({(*it)[1].str(), type});
  }
  return out;
}

/// docs/link.md's sentence "**Telemetry**, in wire order: `tick` (u32), `mode`,
/// ... (u8 each), ...": each run of `names` takes the type in the parentheses
/// that follow it.
std::vector<WireField> documented_telemetry_fields() {
  const std::string text = between(read_file(BALLWHEEL_LINK_DOC), "**Telemetry**, in wire order:", "\n\n");
  std::vector<WireField> out;
  const std::regex token(R"re(`([a-z0-9_]+)`|\(([^)]*)\))re");
  const std::regex type(R"re(\b(u8|u16|u32|f32|bool)\b)re");
  std::size_t pending = 0;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), token); it != std::sregex_iterator(); ++it) {
    if ((*it)[1].matched) {
      out.push_back({(*it)[1].str(), ""});
      ++pending;
      continue;
    }
    std::smatch t;
    const std::string inside = (*it)[2].str();
    if (pending == 0 || !std::regex_search(inside, t, type)) continue;
    for (std::size_t i = out.size() - pending; i < out.size(); ++i) out[i].type = t[1].str();
    pending = 0;
  }
  // Names after the last type (e.g. the sentence on the sample time) are not fields.
  out.resize(out.size() - pending);
  return out;
}

TEST(LinkDocs, TelemetryBytesAreWhereTheDocsAndThePythonDecoderSay) {
  // Encoded by the C++ code with a different value in every field, the frame's
  // payload must hold each field at the offset and with the type that the two
  // descriptions written apart from messages.hpp give: docs/link.md's sentence
  // and the QEMU tests' decoder. Two fields swapped in Telemetry::fields() (the
  // host's encoder and decoder would still agree with each other) fail here.
  const std::vector<WireField> py = python_telemetry_fields();
  const std::vector<WireField> doc = documented_telemetry_fields();
  ASSERT_GE(py.size(), 10U) << "no TELEMETRY list in " << BALLWHEEL_LINK_CODEC;
  ASSERT_EQ(doc.size(), py.size()) << "docs/link.md's Telemetry sentence and link_codec.py list different fields";
  for (std::size_t i = 0; i < py.size(); ++i) {
    EXPECT_EQ(doc[i].name, py[i].name) << "field " << i;
    EXPECT_EQ(doc[i].type, py[i].type) << py[i].name;
  }

  link::Telemetry t{};
  t.tick = 0x1122'3344U;
  t.mode = 0x02;
  t.fault = 0x0B;
  t.arm = 0x03;
  t.law_flags = 0x05;
  t.encoder_count = 0xA1B2;
  t.adc_code = 0x0C3D;
  t.theta1_rad = 0.125F;
  t.theta2_rad = -3.5F;
  t.theta1_dot_rad_s = 1.75F;
  t.theta2_dot_rad_s = -40.25F;
  t.normal_force_n = 0.40625F;
  t.normal_force_check_n = 0.3984375F;
  t.law_v = -23.5F;
  t.commanded_v = -20.0F;
  t.dac_code = 0x0123;
  t.skipped_periods = 0x0007;
  t.tick_cycles = 0x0004'1A2BU;
  // The same values by name (the order is the descriptions' business).
  const auto f32 = [](float v) { return static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(v)); };
  const std::map<std::string, std::uint64_t> expected = {
      {"tick", t.tick},
      {"mode", t.mode},
      {"fault", t.fault},
      {"arm", t.arm},
      {"law_flags", t.law_flags},
      {"encoder_count", t.encoder_count},
      {"adc_code", t.adc_code},
      {"theta1_rad", f32(t.theta1_rad)},
      {"theta2_rad", f32(t.theta2_rad)},
      {"theta1_dot_rad_s", f32(t.theta1_dot_rad_s)},
      {"theta2_dot_rad_s", f32(t.theta2_dot_rad_s)},
      {"normal_force_n", f32(t.normal_force_n)},
      {"normal_force_check_n", f32(t.normal_force_check_n)},
      {"law_v", f32(t.law_v)},
      {"commanded_v", f32(t.commanded_v)},
      {"dac_code", t.dac_code},
      {"skipped_periods", t.skipped_periods},
      {"tick_cycles", t.tick_cycles},
  };
  EXPECT_EQ(expected.size(), py.size()) << "a Telemetry field this test does not know (or knows no more)";

  link::FrameBuffer buf{};
  const std::size_t n = link::encode_frame(t, 0x0102, buf);
  ASSERT_GT(n, 0U);
  link::Deframer d;
  link::DeframeStatus status = link::DeframeStatus::kNone;
  for (std::size_t i = 0; i < n; ++i) status = d.push(buf[i]);
  ASSERT_EQ(status, link::DeframeStatus::kFrame);
  const std::span<const std::uint8_t> payload = d.frame().payload;
  std::size_t at = 0;
  for (const WireField& f : py) {
    const std::size_t size = wire_size(f.type);
    ASSERT_GT(size, 0U) << f.name;
    ASSERT_LE(at + size, payload.size()) << f.name << " lies past the payload's end";
    std::uint64_t got = 0;
    for (std::size_t k = 0; k < size; ++k) got |= static_cast<std::uint64_t>(payload[at + k]) << (8U * k);
    const auto e = expected.find(f.name);
    if (e == expected.end()) {
      ADD_FAILURE() << "a field this test does not set: " << f.name;
    } else {
      EXPECT_EQ(got, e->second) << f.name << " at byte " << at << " (" << f.type << ")";
    }
    at += size;
  }
  EXPECT_EQ(at, payload.size()) << "the descriptions' fields do not fill the payload";
}

}  // namespace

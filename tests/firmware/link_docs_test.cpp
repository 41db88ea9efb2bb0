// docs/link.md's generated sections are the code's: the message table (ids and
// sizes from link/messages.hpp), the utilisation at the board's baud, and the
// parameter table (kParameterTable). On a difference the test prints the
// section as it must read (and writes it next to the test binary), so a change
// to a message or a row cannot leave the page behind.
#include <gtest/gtest.h>

#include <array>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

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

}  // namespace

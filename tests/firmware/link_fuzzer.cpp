// libFuzzer target for the link (opt-in: BALLWHEEL_LIBFUZZER, clang only;
// docs/link.md has the commands). One input is a byte stream to the board:
// it goes through the board's application layer (chunked, with the loop
// ticking between chunks) and through the host side's deframer and every
// message decoder. Sanitizers catch what goes out of bounds; the checks below
// catch a command applied that was never received, or a board frame the host
// cannot read.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel_test/link_rig.hpp"

namespace {

namespace link = ballwheel::link;

void check(bool ok) {
  if (!ok) std::abort();
}

int decode_everything(const link::FrameView& f) {
  int ok = 0;
  const auto try_one = [&](auto m) { ok += link::decode_payload(f, m) ? 1 : 0; };
  try_one(link::HelloRequest{});
  try_one(link::CommandRequest{});
  try_one(link::LogControl{});
  try_one(link::CountersRequest{});
  try_one(link::ParamListRequest{});
  try_one(link::ParamGetRequest{});
  try_one(link::ParamSetRequest{});
  try_one(link::ParamSaveRequest{});
  try_one(link::ParamDefaultsRequest{});
  try_one(link::PilSensor{});
  try_one(link::PilStart{});
  try_one(link::PilStop{});
  try_one(link::Hello{});
  try_one(link::CommandAck{});
  try_one(link::Telemetry{});
  try_one(link::Counters{});
  try_one(link::Nack{});
  try_one(link::LogAck{});
  try_one(link::ParamInfo{});
  try_one(link::ParamSetAck{});
  try_one(link::ParamSaveAck{});
  try_one(link::ParamListEnd{});
  try_one(link::PilActuator{});
  try_one(link::PilStartAck{});
  try_one(link::PilStopAck{});
  return ok;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // The host side: every frame decodes as at most one message.
  link::Deframer host;
  for (std::size_t i = 0; i < size; ++i) {
    if (host.push(data[i]) == link::DeframeStatus::kFrame) check(decode_everything(host.frame()) <= 1);
  }
  // The board.
  ballwheel::test::Board b;
  ballwheel::test::Host reader(b.port);
  b.hw.adc = 2048;
  for (std::size_t i = 0; i < size; i += 16) {
    for (std::size_t k = i; k < i + 16 && k < size; ++k) b.port.to_board.push_back(data[k]);
    b.run(1);
    (void)reader.receive();
  }
  b.run(200);
  (void)reader.receive();
  const link::Counters c = b.application.counters();
  check(c.commands_applied == c.commands_received);
  check(c.rx_bytes == size);
  check(reader.bad_frames == 0);
  return 0;
}

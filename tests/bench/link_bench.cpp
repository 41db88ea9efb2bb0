// The host's decode throughput on the link (docs/performance.md): frames/s
// of Telemetry, the stream ballwheel-link record reads at 1 kHz.
//   link/decode  Deframer (COBS, length, CRC-16) + Telemetry's field decode
//   link/client  the same through LinkClient (version, id, payload and
//                enumeration checks, sequence numbers, the handler): what
//                ballwheel-link does per frame, minus the socket
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel/sim/link_client.hpp"
#include "ballwheel/sim/link_transport.hpp"

namespace {

namespace link = ballwheel::link;

/// `count` telemetry frames of a plausible run (varied values, so that COBS
/// and the CRC see varied bytes), back to back as on the wire.
std::vector<std::uint8_t> stream(std::uint32_t count = 1000) {
  std::vector<std::uint8_t> out;
  link::FrameBuffer buf{};
  for (std::uint32_t i = 0; i < count; ++i) {
    link::Telemetry t{};
    t.tick = 1000 + i;
    t.mode = 1;
    t.encoder_count = static_cast<std::uint16_t>(i * 3);
    t.adc_code = static_cast<std::uint16_t>(2048 + (i % 200));
    t.theta1_rad = 0.05F - 1e-5F * static_cast<float>(i);
    t.theta2_rad = 1e-3F * static_cast<float>(i);
    t.theta1_dot_rad_s = -0.01F;
    t.theta2_dot_rad_s = 0.4F;
    t.normal_force_n = 0.41F;
    t.normal_force_check_n = 0.41F;
    t.law_v = -1.1F + 1e-4F * static_cast<float>(i);
    t.commanded_v = t.law_v;
    t.dac_code = 1950;
    t.tick_cycles = 5200 + (i % 50);
    const std::size_t n = link::encode_frame(t, static_cast<std::uint16_t>(i), buf);
    out.insert(out.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  }
  return out;
}

void BM_Decode(benchmark::State& state) {
  const std::vector<std::uint8_t> bytes = stream();
  link::Deframer d;
  std::int64_t frames = 0;
  for (auto _ : state) {
    for (const std::uint8_t b : bytes) {
      if (d.push(b) == link::DeframeStatus::kFrame) {
        link::Telemetry t{};
        const bool ok = link::decode_payload(d.frame(), t);
        benchmark::DoNotOptimize(ok);
        benchmark::DoNotOptimize(t);
        ++frames;
      }
    }
  }
  state.SetItemsProcessed(frames);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(bytes.size()));
  state.counters["bytes_per_frame"] = static_cast<double>(bytes.size()) / 1000.0;
}
BENCHMARK(BM_Decode)->Name("link/decode");

/// Hands out a prepared stream of 2^16 frames (every sequence number once, so
/// that the stream continues in sequence when it starts again), over and over.
class MemoryTransport final : public ballwheel::sim::Transport {
 public:
  std::size_t read(std::span<std::uint8_t> out, std::chrono::milliseconds /*timeout*/) override {
    if (pos_ >= bytes_.size()) pos_ = 0;
    const std::size_t n = std::min(out.size(), bytes_.size() - pos_);
    std::copy_n(bytes_.begin() + static_cast<std::ptrdiff_t>(pos_), n, out.begin());
    pos_ += n;
    return n;
  }
  void write(std::span<const std::uint8_t> /*bytes*/, std::chrono::milliseconds /*timeout*/) override {}
  [[nodiscard]] std::string name() const override { return "memory"; }
 private:
  std::vector<std::uint8_t> bytes_ = stream(65536);
  std::size_t pos_ = 0;
};

void BM_Client(benchmark::State& state) {
  MemoryTransport t;
  ballwheel::sim::LinkClient c(t, std::chrono::milliseconds(1000));
  std::int64_t frames = 0;
  float sum = 0.0F;
  c.on_telemetry([&](const link::Telemetry& m, std::uint16_t) {
    ++frames;
    sum += m.theta1_rad;
  });
  for (auto _ : state) c.pump(std::chrono::milliseconds(0));
  benchmark::DoNotOptimize(sum);
  state.SetItemsProcessed(frames);
  if (c.counters().bad_frames() != 0 || c.counters().lost_frames != 0) state.SkipWithError("frames were refused");
}
BENCHMARK(BM_Client)->Name("link/client");

}  // namespace

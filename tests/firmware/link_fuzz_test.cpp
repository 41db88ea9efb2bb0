// Fuzzing the link with a fixed seed (the same bytes every run), in the normal
// suite and under the asan preset (ASan + UBSan: any read or write outside a
// buffer, any undefined arithmetic, fails the run):
//
//  - the decoder: a million random and mutated frames into link::Deframer and
//    every message's decoder. Each piece between delimiters is classified by
//    a reference written here (a plain COBS decoder and a bit-by-bit CRC-16),
//    and the deframer must say the same about every one;
//  - the board: 200 000 frames (valid requests, bit flips, truncations,
//    replays, other protocol versions, oversized and random bytes) into the
//    application layer with the loop ticking. Its counters must equal the
//    reference's counts, and the commands applied must be exactly the valid,
//    new command frames: nothing else is ever acted on.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <algorithm>
#include <bit>
#include <random>
#include <vector>

#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel_test/link_rig.hpp"

namespace {

namespace link = ballwheel::link;
using Bytes = std::vector<std::uint8_t>;
using link::DeframeStatus;

/// The reference classification of the bytes between two delimiters.
DeframeStatus reference_classify(const Bytes& piece) {
  if (piece.empty()) return DeframeStatus::kNone;
  if (piece.size() > link::kMaxFrame - 1) return DeframeStatus::kOversized;
  static thread_local Bytes body;  // reused: the fuzz loops call this millions of times
  body.clear();
  std::size_t i = 0;
  while (i < piece.size()) {
    const std::size_t code = piece[i++];
    if (code == 0) return DeframeStatus::kCobsError;
    for (std::size_t k = 1; k < code; ++k) {
      if (i >= piece.size() || piece[i] == 0) return DeframeStatus::kCobsError;
      body.push_back(piece[i++]);
    }
    if (code != 0xFF && i < piece.size()) body.push_back(0);
  }
  if (body.size() > link::kMaxBody) return DeframeStatus::kOversized;
  if (body.size() < 6) return DeframeStatus::kTooShort;
  std::uint32_t c = 0xFFFF;
  for (std::size_t j = 0; j + 2 < body.size(); ++j) {
    c ^= static_cast<std::uint32_t>(body[j]) << 8U;
    for (int b = 0; b < 8; ++b) c = (c & 0x8000U) != 0U ? ((c << 1U) ^ 0x1021U) & 0xFFFFU : (c << 1U) & 0xFFFFU;
  }
  const std::uint32_t got = static_cast<std::uint32_t>(body[body.size() - 2]) | (static_cast<std::uint32_t>(body[body.size() - 1]) << 8U);
  return c == got ? DeframeStatus::kFrame : DeframeStatus::kCrcError;
}

template <class M>
Bytes frame_of(const M& m, std::uint16_t seq) {
  link::FrameBuffer buf{};
  const std::size_t n = link::encode_frame(m, seq, buf);
  return Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
}

/// COBS-encodes a body and appends the delimiter.
Bytes framed(const Bytes& body) {
  Bytes out(link::cobs_max_encoded_size(body.size()));
  out.resize(link::cobs_encode(body, out));
  out.push_back(0);
  return out;
}

Bytes body_of(const Bytes& frame) {
  Bytes out(frame.size());
  const link::CobsDecoded d = link::cobs_decode(std::span(frame).first(frame.size() - 1), out);
  out.resize(d.size);
  return out;
}

/// A random request of the host, as a frame (valid by construction).
class Requests {
 public:
  explicit Requests(std::mt19937_64& rng) : rng_(rng) {}
  /// Returns the frame; `command` is true for a command the board must apply.
  Bytes next(std::uint16_t seq, bool& command) {
    command = false;
    switch (rng_() % 8U) {
      case 0: {
        link::CommandRequest c{};
        c.command = static_cast<std::uint8_t>(rng_() % 7U);  // 0 and 6: unknown
        c.arg = static_cast<std::uint16_t>(c.command == 5 ? rng_() % 1200U : 0U);
        command = c.command >= 1 && c.command <= 5 && c.arg <= 1000;
        return frame_of(c, seq);
      }
      case 1: {
        link::LogControl l{};
        l.decimation = static_cast<std::uint16_t>(rng_() % 1100U);
        return frame_of(l, seq);
      }
      case 2: return frame_of(link::HelloRequest{}, seq);
      case 3: return frame_of(link::CountersRequest{}, seq);
      case 4: {
        link::ParamGetRequest g{};
        g.which.id = static_cast<std::uint16_t>(rng_() % 40U);
        return frame_of(g, seq);
      }
      case 5: {
        link::ParamSetRequest s{};
        const std::size_t n = 1 + rng_() % 4U;
        for (std::size_t i = 0; i < n; ++i) {
          link::ParamAssignment a{};
          a.which.id = static_cast<std::uint16_t>(rng_() % 35U);
          a.value = std::bit_cast<float>(static_cast<std::uint32_t>(rng_()));
          s.values.push_back(a);
        }
        return frame_of(s, seq);
      }
      case 6: return frame_of(link::ParamListRequest{}, seq);
      default: {
        link::CommandRequest c{};
        c.command = static_cast<std::uint8_t>(link::Command::kResetFault);
        command = true;
        return frame_of(c, seq);
      }
    }
  }

 private:
  std::mt19937_64& rng_;
};

/// Flips 1 to 3 bits of a body after its CRC (CRC-16/CCITT detects every such change).
Bytes flip_bits(const Bytes& frame, std::mt19937_64& rng) {
  Bytes body = body_of(frame);
  const std::size_t flips = 1 + rng() % 3U;
  std::size_t last = body.size() * 8;
  for (std::size_t f = 0; f < flips; ++f) {
    std::size_t bit = rng() % (body.size() * 8);
    if (bit == last) bit = (bit + 1) % (body.size() * 8);
    body[bit / 8] ^= static_cast<std::uint8_t>(1U << (bit % 8));
    last = bit;
  }
  return framed(body);
}

/// Random bytes, then a delimiter; redrawn until no piece of it is a good frame.
Bytes random_bytes(std::mt19937_64& rng) {
  for (;;) {
    Bytes b(1 + rng() % 80U);
    for (auto& x : b) x = static_cast<std::uint8_t>(rng() % 5U == 0 ? 0 : rng());
    b.push_back(0);
    bool good = false;
    Bytes piece;
    for (const std::uint8_t x : b) {
      if (x != 0) {
        piece.push_back(x);
        continue;
      }
      good = good || reference_classify(piece) == DeframeStatus::kFrame;
      piece.clear();
    }
    if (!good) return b;
  }
}

/// Tallies the reference classification of every piece of a stream.
struct Tally {
  std::uint64_t frames = 0, cobs = 0, short_ = 0, crc = 0, oversized = 0;
  Bytes piece;
  void add(const Bytes& bytes) {
    for (const std::uint8_t x : bytes) {
      if (x != 0) {
        piece.push_back(x);
        continue;
      }
      switch (reference_classify(piece)) {
        case DeframeStatus::kNone: break;
        case DeframeStatus::kFrame: ++frames; break;
        case DeframeStatus::kCobsError: ++cobs; break;
        case DeframeStatus::kTooShort: ++short_; break;
        case DeframeStatus::kCrcError: ++crc; break;
        case DeframeStatus::kOversized: ++oversized; break;
      }
      piece.clear();
    }
  }
};

/// Decodes a frame as every message the link has (the host tool's side).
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

TEST(LinkFuzz, TheDecoderAgreesWithTheReferenceOnAMillionRandomAndMutatedFrames) {
  constexpr int kFrames = 1'000'000;
  std::mt19937_64 rng(20240614);
  Requests requests(rng);
  link::Deframer d;
  Bytes piece;
  std::uint64_t by_kind[6] = {};
  std::uint64_t decoded = 0, bytes = 0, disagreements = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kFrames; ++i) {
    bool command = false;
    Bytes f = requests.next(static_cast<std::uint16_t>(i), command);
    switch (rng() % 6U) {
      case 0: break;                         // valid
      case 1: f = flip_bits(f, rng); break;  // corrupted
      case 2: {                              // any byte of the wire form changed
        f[rng() % f.size()] = static_cast<std::uint8_t>(rng());
        break;
      }
      case 3: f.erase(f.begin() + static_cast<std::ptrdiff_t>(rng() % f.size()), f.end() - 1); break;  // truncated
      case 4: {                                                                                          // oversized
        f.assign(259 + rng() % 16U, 0x41);  // one byte too many, or a few
        f.push_back(0);
        break;
      }
      default: {  // random bytes, zeros included
        f.resize(1 + rng() % 120U);
        for (auto& x : f) x = static_cast<std::uint8_t>(rng() % 6U == 0 ? 0 : rng());
        f.push_back(0);
        break;
      }
    }
    bytes += f.size();
    for (const std::uint8_t x : f) {
      const DeframeStatus got = d.push(x);
      if (x != 0) {
        piece.push_back(x);
        if (got != DeframeStatus::kNone) ++disagreements;
        continue;
      }
      const DeframeStatus want = reference_classify(piece);
      piece.clear();
      if (got != want) ++disagreements;
      ++by_kind[static_cast<int>(got)];
      if (got == DeframeStatus::kFrame) decoded += static_cast<std::uint64_t>(decode_everything(d.frame()));
    }
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(disagreements, 0U);
  EXPECT_GT(by_kind[static_cast<int>(DeframeStatus::kFrame)], 150'000U);
  EXPECT_GT(by_kind[static_cast<int>(DeframeStatus::kCrcError)], 100'000U);
  EXPECT_GT(by_kind[static_cast<int>(DeframeStatus::kCobsError)], 10'000U);
  EXPECT_GT(by_kind[static_cast<int>(DeframeStatus::kTooShort)], 10'000U);
  EXPECT_GT(by_kind[static_cast<int>(DeframeStatus::kOversized)], 100'000U);
  EXPECT_GT(decoded, 100'000U);
  std::printf("decoder fuzz: %d frames, %llu bytes in %.2f s: %llu good, %llu CRC, %llu COBS, %llu short, "
              "%llu oversized; %llu decodes\n",
              kFrames, static_cast<unsigned long long>(bytes), s,
              static_cast<unsigned long long>(by_kind[1]), static_cast<unsigned long long>(by_kind[4]),
              static_cast<unsigned long long>(by_kind[2]), static_cast<unsigned long long>(by_kind[3]),
              static_cast<unsigned long long>(by_kind[5]), static_cast<unsigned long long>(decoded));
  RecordProperty("frames", kFrames);
}

TEST(LinkFuzz, TheBoardCountsEveryBadFrameAndAppliesOnlyValidNewCommands) {
  constexpr int kFrames = 200'000;
  std::mt19937_64 rng(77);
  Requests requests(rng);
  ballwheel::test::Board b;
  ballwheel::test::Host h(b.port);
  b.hw.adc = 2048;
  Tally sent;
  std::uint64_t valid_commands = 0, replays = 0, wrong_version = 0;
  std::uint16_t seq = 1;
  std::vector<Bytes> history(64);  // the last 64 valid frames sent, for replays (all older than the newest)
  std::size_t history_size = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kFrames; ++i) {
    bool command = false;
    Bytes f;
    const unsigned kind = static_cast<unsigned>(rng() % 20U);
    if (kind < 6) {  // valid and new
      f = requests.next(seq++, command);
      valid_commands += command ? 1U : 0U;
      history[history_size++ % history.size()] = f;
    } else if (kind < 9) {  // corrupted: bits flipped after the CRC
      // Damaged frames carry a used sequence number: were one to pass by chance, it would be a replay.
      f = flip_bits(requests.next(static_cast<std::uint16_t>(seq - 1U), command), rng);
    } else if (kind < 11) {  // truncated
      f = requests.next(static_cast<std::uint16_t>(seq - 1U), command);
      f.erase(f.begin() + static_cast<std::ptrdiff_t>(rng() % (f.size() - 1)), f.end() - 1);  // at least one byte
    } else if (kind < 13 && history_size > 0) {  // replayed: one of the last frames again
      f = history[rng() % std::min(history_size, history.size())];
      // A Hello request changes nothing and is always answered: not a replay.
      if (body_of(f)[1] != static_cast<std::uint8_t>(link::MessageId::kHelloRequest)) ++replays;
    } else if (kind < 14) {  // another protocol version, good CRC
      Bytes body = body_of(requests.next(static_cast<std::uint16_t>(seq - 1U), command));
      body[0] = static_cast<std::uint8_t>(link::kProtocolVersion + 1U + rng() % 250U);  // never kProtocolVersion
      body.resize(body.size() - 2);
      const std::uint16_t crc = link::crc16_ccitt(body);
      body.push_back(static_cast<std::uint8_t>(crc & 0xFF));
      body.push_back(static_cast<std::uint8_t>(crc >> 8));
      f = framed(body);
      ++wrong_version;
    } else if (kind < 15) {  // oversized
      f.assign(259 + rng() % 16U, 0x7E);
      f.push_back(0);
    } else {  // random bytes
      f = random_bytes(rng);
    }
    sent.add(f);
    h.send_raw(f);
    if (i % 4 == 3) {
      b.run(1);
      (void)h.receive();
    }
  }
  b.run(2000);  // everything queued is applied and answered
  (void)h.receive();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const link::Counters c = b.application.counters();
  EXPECT_EQ(c.cobs_errors, sent.cobs);
  EXPECT_EQ(c.too_short, sent.short_);
  EXPECT_EQ(c.crc_errors, sent.crc);
  EXPECT_EQ(c.oversized, sent.oversized);
  EXPECT_EQ(c.frames_ok + c.wrong_version + c.replayed, sent.frames);
  EXPECT_EQ(c.wrong_version, wrong_version);
  EXPECT_EQ(c.replayed, replays);
  EXPECT_EQ(c.commands_received, valid_commands);
  EXPECT_EQ(c.commands_applied, valid_commands);
  EXPECT_EQ(h.bad_frames, 0U);  // and what the board sent back is whole
  std::printf("board fuzz: %d frames in %.2f s: %llu valid commands applied, %llu replays, %llu CRC, %llu COBS, "
              "%llu short, %llu oversized, %llu other versions refused\n",
              kFrames, s, static_cast<unsigned long long>(valid_commands), static_cast<unsigned long long>(replays),
              static_cast<unsigned long long>(sent.crc), static_cast<unsigned long long>(sent.cobs),
              static_cast<unsigned long long>(sent.short_), static_cast<unsigned long long>(sent.oversized),
              static_cast<unsigned long long>(wrong_version));
  RecordProperty("frames", kFrames);
}

}  // namespace

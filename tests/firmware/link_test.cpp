// The wire format (firmware/include/ballwheel/link/): the CRCs against their
// published check values and a bit-by-bit reference, COBS against the
// examples of its description (Cheshire and Baker; the Wikipedia table), the
// frame layout byte by byte, every message's round trip (encode -> frame ->
// deframe -> decode, field by field), and the deframer's answer to corrupt,
// truncated, oversized and unframed input.
#include <gtest/gtest.h>

#include <cstdint>
#include <numeric>
#include <random>
#include <span>
#include <vector>

#include "ballwheel/link/cobs.hpp"
#include "ballwheel/link/crc.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"

namespace {

namespace link = ballwheel::link;
using Bytes = std::vector<std::uint8_t>;

/// CRC-16/CCITT-FALSE bit by bit.
std::uint16_t reference_crc16(const Bytes& bytes) {
  std::uint32_t c = 0xFFFFU;
  for (const std::uint8_t b : bytes) {
    c ^= static_cast<std::uint32_t>(b) << 8U;
    for (int k = 0; k < 8; ++k) c = (c & 0x8000U) != 0U ? ((c << 1U) ^ 0x1021U) & 0xFFFFU : (c << 1U) & 0xFFFFU;
  }
  return static_cast<std::uint16_t>(c);
}

const Bytes kCheck{'1', '2', '3', '4', '5', '6', '7', '8', '9'};

TEST(LinkCrc, CheckValuesOfTheStandards) {
  EXPECT_EQ(link::crc16_ccitt(kCheck), 0x29B1U);  // CRC-16/CCITT-FALSE
  EXPECT_EQ(link::crc32(kCheck), 0xCBF43926U);    // CRC-32/ISO-HDLC
  EXPECT_EQ(reference_crc16(kCheck), 0x29B1U);
}

TEST(LinkCrc, TableDrivenEqualsBitByBitOnRandomData) {
  std::mt19937 rng(7);
  for (int n = 0; n < 300; ++n) {
    Bytes b(static_cast<std::size_t>(n));
    for (auto& x : b) x = static_cast<std::uint8_t>(rng());
    EXPECT_EQ(link::crc16_ccitt(b), reference_crc16(b)) << n;
  }
  // Incremental CRC-32 equals one pass.
  const Bytes a{1, 2, 3, 4, 5, 6, 7};
  const std::uint32_t s = link::crc32_update(link::crc32_update(link::kCrc32Init, std::span(a).first(3)),
                                             std::span(a).subspan(3));
  EXPECT_EQ(link::crc32_final(s), link::crc32(a));
}

Bytes cobs(const Bytes& in) {
  Bytes out(link::cobs_max_encoded_size(in.size()));
  const std::size_t n = link::cobs_encode(in, out);
  out.resize(n);
  return out;
}

Bytes uncobs(const Bytes& in, bool& ok) {
  Bytes out(in.size() + 1);
  const link::CobsDecoded d = link::cobs_decode(in, out);
  ok = d.ok;
  out.resize(d.size);
  return out;
}

Bytes range(int from, int to) {  // from..to inclusive
  Bytes b;
  for (int v = from; v <= to; ++v) b.push_back(static_cast<std::uint8_t>(v));
  return b;
}

Bytes cat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& p : parts) {
    for (const std::uint8_t b : p) out.push_back(b);
  }
  return out;
}

TEST(LinkCobs, TheDescriptionsExamples) {
  struct Case {
    Bytes data, encoded;
  };
  const std::vector<Case> cases = {
      {{0x00}, {0x01, 0x01}},
      {{0x00, 0x00}, {0x01, 0x01, 0x01}},
      {{0x00, 0x11, 0x00}, {0x01, 0x02, 0x11, 0x01}},
      {{0x11, 0x22, 0x00, 0x33}, {0x03, 0x11, 0x22, 0x02, 0x33}},
      {{0x11, 0x22, 0x33, 0x44}, {0x05, 0x11, 0x22, 0x33, 0x44}},
      {{0x11, 0x00, 0x00, 0x00}, {0x02, 0x11, 0x01, 0x01, 0x01}},
      {range(0x01, 0xFE), cat({{0xFF}, range(0x01, 0xFE)})},
      {cat({{0x00}, range(0x01, 0xFE)}), cat({{0x01, 0xFF}, range(0x01, 0xFE)})},
      {range(0x01, 0xFF), cat({{0xFF}, range(0x01, 0xFE), {0x02, 0xFF}})},
      {cat({range(0x02, 0xFF), {0x00}}), cat({{0xFF}, range(0x02, 0xFF), {0x01, 0x01}})},
      {cat({range(0x03, 0xFF), {0x00, 0x01}}), cat({{0xFE}, range(0x03, 0xFF), {0x02, 0x01}})},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(cobs(c.data), c.encoded);
    bool ok = false;
    EXPECT_EQ(uncobs(c.encoded, ok), c.data);
    EXPECT_TRUE(ok);
  }
  // A redundant final empty block (01) decodes to the same data.
  bool ok = false;
  EXPECT_EQ(uncobs(cat({{0xFF}, range(0x01, 0xFE), {0x01}}), ok), range(0x01, 0xFE));
  EXPECT_TRUE(ok);
}

TEST(LinkCobs, RejectsZerosInsideAndBlocksPastTheEnd) {
  bool ok = true;
  (void)uncobs({0x03, 0x11}, ok);  // the block claims two data bytes, one follows
  EXPECT_FALSE(ok);
  (void)uncobs({0x03, 0x00, 0x11}, ok);
  EXPECT_FALSE(ok);
  (void)uncobs({0x00}, ok);
  EXPECT_FALSE(ok);
  Bytes out(1);
  EXPECT_FALSE(link::cobs_decode(Bytes{0x03, 0x11, 0x22}, out).ok);  // output does not fit
}

TEST(LinkCobs, RoundTripOfRandomDataHasNoZeroAndBoundedOverhead) {
  std::mt19937 rng(11);
  for (int n = 0; n <= 600; n += 7) {
    Bytes b(static_cast<std::size_t>(n));
    for (auto& x : b) x = static_cast<std::uint8_t>(rng() % 4U == 0 ? 0 : rng());
    const Bytes e = cobs(b);
    EXPECT_LE(e.size(), static_cast<std::size_t>(n) + static_cast<std::size_t>(n) / 254U + 1U);
    EXPECT_EQ(std::count(e.begin(), e.end(), 0), 0);
    bool ok = false;
    EXPECT_EQ(uncobs(e, ok), b);
    EXPECT_TRUE(ok);
  }
}

/// Feeds bytes to a deframer; returns the statuses other than kNone and the frames.
struct Fed {
  std::vector<link::DeframeStatus> statuses;
  std::vector<Bytes> payloads;
  std::vector<link::FrameView> headers;
};
Fed feed(link::Deframer& d, const Bytes& bytes) {
  Fed f;
  for (const std::uint8_t b : bytes) {
    const link::DeframeStatus s = d.push(b);
    if (s == link::DeframeStatus::kNone) continue;
    f.statuses.push_back(s);
    if (s == link::DeframeStatus::kFrame) {
      f.headers.push_back(d.frame());
      f.payloads.emplace_back(d.frame().payload.begin(), d.frame().payload.end());
    }
  }
  return f;
}

template <class M>
Bytes frame_of(const M& m, std::uint16_t seq) {
  link::FrameBuffer buf{};
  const std::size_t n = link::encode_frame(m, seq, buf);
  return Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
}

TEST(LinkFrame, LayoutIsVersionIdSequencePayloadCrcLittleEndian) {
  link::CommandRequest c{};
  c.command = static_cast<std::uint8_t>(link::Command::kStartExperiment);
  c.arg = 0x0203;
  const Bytes wire = frame_of(c, 0x1234);
  ASSERT_FALSE(wire.empty());
  EXPECT_EQ(wire.back(), 0x00);  // the delimiter
  EXPECT_EQ(std::count(wire.begin(), wire.end() - 1, 0), 0);
  bool ok = false;
  const Bytes body = uncobs(Bytes(wire.begin(), wire.end() - 1), ok);
  ASSERT_TRUE(ok);
  const Bytes head{0x03, 0x02, 0x34, 0x12, 0x05, 0x03, 0x02};  // version 3, id 0x02, seq LE, command, arg LE
  ASSERT_EQ(body.size(), head.size() + 2);
  EXPECT_EQ(Bytes(body.begin(), body.begin() + 7), head);
  const std::uint16_t crc = reference_crc16(head);
  EXPECT_EQ(body[7], crc & 0xFFU);
  EXPECT_EQ(body[8], crc >> 8U);
  // A float field: IEEE 754 bits, little-endian (1.5f = 0x3FC00000).
  link::LogAck a{};
  link::Telemetry t{};
  t.theta1_rad = 1.5F;
  const Bytes tw = frame_of(t, 0);
  const Bytes tb = uncobs(Bytes(tw.begin(), tw.end() - 1), ok);
  ASSERT_TRUE(ok);
  // tick u32, 4 u8, 2 u16: theta1 starts at payload byte 12.
  EXPECT_EQ(Bytes(tb.begin() + 4 + 12, tb.begin() + 4 + 16), (Bytes{0x00, 0x00, 0xC0, 0x3F}));
  (void)a;
}

TEST(LinkFrame, TheTelemetryFrameIsSixtyBytes) {
  EXPECT_TRUE(link::fixed_size<link::Telemetry>());
  EXPECT_EQ(link::max_payload_size<link::Telemetry>(), 52U);
  EXPECT_EQ(link::frame_size(52), 60U);  // 4 header + 52 + 2 CRC, 1 COBS, 1 delimiter
  link::Telemetry t{};
  t.tick = 0x01020304;
  EXPECT_EQ(frame_of(t, 7).size(), 60U);
}

/// Fills every field of a message with a distinct nonzero pattern.
class Filler {
 public:
  void operator()(std::uint8_t& v) { v = static_cast<std::uint8_t>(next() | 1U); }
  void operator()(bool& v) { v = true; }
  void operator()(std::uint16_t& v) { v = static_cast<std::uint16_t>(next() | 0x8001U); }
  void operator()(std::uint32_t& v) { v = next() | 0x80000001U; }
  void operator()(std::int16_t& v) { v = static_cast<std::int16_t>(-static_cast<int>(next() % 30000U) - 1); }
  void operator()(std::int32_t& v) { v = -static_cast<std::int32_t>(next() % 1000000U) - 1; }
  void operator()(float& v) { v = -1.25F * static_cast<float>(next() % 1000U + 1U); }
  template <std::size_t N>
  void operator()(link::Text<N>& t) {
    std::string s;
    for (std::size_t i = 0; i < N; ++i) s.push_back(static_cast<char>('a' + (next() % 26U)));
    t.assign(s);
  }
  template <class T, std::size_t N>
  void operator()(link::List<T, N>& l) {
    l.size = 0;
    for (std::size_t i = 0; i < N; ++i) {
      T item{};
      T::fields(item, *this);
      l.push_back(item);
    }
  }

 private:
  std::uint32_t next() { return state_ = state_ * 1664525U + 1013904223U; }
  std::uint32_t state_ = 12345;
};

template <class M>
void expect_round_trip(std::uint16_t seq) {
  M m{};
  Filler f;
  M::fields(m, f);
  const Bytes wire = frame_of(m, seq);
  ASSERT_FALSE(wire.empty()) << static_cast<int>(M::kId);
  EXPECT_LE(wire.size(), link::frame_size(link::max_payload_size<M>()));
  link::Deframer d;
  const Fed fed = feed(d, wire);
  ASSERT_EQ(fed.statuses.size(), 1U);
  ASSERT_EQ(fed.statuses[0], link::DeframeStatus::kFrame);
  EXPECT_EQ(fed.headers[0].version, link::kProtocolVersion);
  EXPECT_EQ(fed.headers[0].message_id, static_cast<std::uint8_t>(M::kId));
  EXPECT_EQ(fed.headers[0].sequence, seq);
  link::FrameView view = fed.headers[0];
  view.payload = fed.payloads[0];
  M back{};
  ASSERT_TRUE(link::decode_payload(view, back)) << static_cast<int>(M::kId);
  EXPECT_TRUE(back == m) << static_cast<int>(M::kId);  // every field (operator== is the fields')
  M empty{};
  if constexpr (link::max_payload_size<M>() > 0) {
    EXPECT_FALSE(back == empty);
  }
}

TEST(LinkMessages, EveryMessageRoundTripsFieldByField) {
  expect_round_trip<link::HelloRequest>(1);
  expect_round_trip<link::CommandRequest>(2);
  expect_round_trip<link::LogControl>(3);
  expect_round_trip<link::CountersRequest>(4);
  expect_round_trip<link::ParamListRequest>(5);
  expect_round_trip<link::ParamGetRequest>(6);
  expect_round_trip<link::ParamSetRequest>(7);
  expect_round_trip<link::ParamSaveRequest>(8);
  expect_round_trip<link::ParamDefaultsRequest>(9);
  expect_round_trip<link::PilSensor>(10);
  expect_round_trip<link::PilStart>(21);
  expect_round_trip<link::PilStop>(23);
  expect_round_trip<link::Hello>(11);
  expect_round_trip<link::CommandAck>(12);
  expect_round_trip<link::Telemetry>(13);
  expect_round_trip<link::Counters>(14);
  expect_round_trip<link::Nack>(15);
  expect_round_trip<link::LogAck>(16);
  expect_round_trip<link::ParamInfo>(17);
  expect_round_trip<link::ParamSetAck>(18);
  expect_round_trip<link::ParamSaveAck>(19);
  expect_round_trip<link::ParamListEnd>(20);
  expect_round_trip<link::PilActuator>(0xFFFF);
  expect_round_trip<link::PilStartAck>(22);
  expect_round_trip<link::PilStopAck>(24);
}

TEST(LinkMessages, APayloadMustBeExactlyItsMessage) {
  link::FrameView f{};
  f.message_id = static_cast<std::uint8_t>(link::MessageId::kCommand);
  const Bytes good{0x01, 0x00, 0x00};
  f.payload = good;
  link::CommandRequest c{};
  EXPECT_TRUE(link::decode_payload(f, c));
  const Bytes longer{0x01, 0x00, 0x00, 0x00};
  f.payload = longer;
  EXPECT_FALSE(link::decode_payload(f, c));
  const Bytes shorter{0x01, 0x00};
  f.payload = shorter;
  EXPECT_FALSE(link::decode_payload(f, c));
  f.message_id = static_cast<std::uint8_t>(link::MessageId::kLogControl);  // another id
  f.payload = good;
  EXPECT_FALSE(link::decode_payload(f, c));
  // A text longer than its capacity, a list longer than its, a bool of 2.
  link::ParamGetRequest g{};
  f.message_id = static_cast<std::uint8_t>(link::MessageId::kParamGet);
  Bytes text{0x00, 0x00, static_cast<std::uint8_t>(link::kMaxNameLength + 1)};
  text.resize(text.size() + link::kMaxNameLength + 1, 'x');
  f.payload = text;
  EXPECT_FALSE(link::decode_payload(f, g));
  link::ParamSetRequest s{};
  f.message_id = static_cast<std::uint8_t>(link::MessageId::kParamSet);
  const Bytes list{0x05};
  f.payload = list;
  EXPECT_FALSE(link::decode_payload(f, s));
  link::PilActuator p{};
  f.message_id = static_cast<std::uint8_t>(link::MessageId::kPilActuator);
  Bytes pil(link::max_payload_size<link::PilActuator>(), 0);
  pil[2] = 2;  // amplifier_enabled
  f.payload = pil;
  EXPECT_FALSE(link::decode_payload(f, p));
  pil[2] = 1;
  f.payload = pil;
  EXPECT_TRUE(link::decode_payload(f, p));
}

TEST(LinkDeframer, CountsCorruptTruncatedOversizedAndResynchronises) {
  link::CommandRequest c{};
  c.command = 1;
  const Bytes good = frame_of(c, 5);
  link::Deframer d;

  // One flipped bit in the body (before COBS): the CRC catches it.
  bool ok = false;
  Bytes body = uncobs(Bytes(good.begin(), good.end() - 1), ok);
  ASSERT_TRUE(ok);
  body[4] ^= 0x10;
  Bytes corrupt = cobs(body);
  corrupt.push_back(0);
  EXPECT_EQ(feed(d, corrupt).statuses, std::vector{link::DeframeStatus::kCrcError});

  // Fewer bytes than a header and a CRC.
  EXPECT_EQ(feed(d, Bytes{0x04, 0x01, 0x02, 0x03, 0x00}).statuses, std::vector{link::DeframeStatus::kTooShort});

  // A COBS block running past the delimiter.
  EXPECT_EQ(feed(d, Bytes{0x09, 0x01, 0x02, 0x00}).statuses, std::vector{link::DeframeStatus::kCobsError});

  // 300 non-zero bytes: oversized, counted once, and the next frame is whole.
  Bytes junk(300, 0x5A);
  junk.push_back(0);
  for (const std::uint8_t b : good) junk.push_back(b);
  const Fed f = feed(d, junk);
  ASSERT_EQ(f.statuses.size(), 2U);
  EXPECT_EQ(f.statuses[0], link::DeframeStatus::kOversized);
  EXPECT_EQ(f.statuses[1], link::DeframeStatus::kFrame);

  // Garbage without a delimiter merges with the next frame (lost), and a lone
  // 0x00 (an empty frame) puts the receiver back in step before it.
  Bytes lost{0x11, 0x22, 0x33};
  for (const std::uint8_t b : good) lost.push_back(b);
  EXPECT_NE(feed(d, lost).statuses, std::vector{link::DeframeStatus::kFrame});
  Bytes saved{0x11, 0x22, 0x33, 0x00};
  for (const std::uint8_t b : good) saved.push_back(b);
  const Fed g = feed(d, saved);
  ASSERT_FALSE(g.statuses.empty());
  EXPECT_EQ(g.statuses.back(), link::DeframeStatus::kFrame);
  EXPECT_EQ(feed(d, Bytes{0x00, 0x00, 0x00}).statuses.size(), 0U);  // empty frames: nothing

  // The longest frame still fits; one more byte does not.
  link::ParamSetRequest big{};
  Filler filler;
  link::ParamSetRequest::fields(big, filler);
  const Bytes longest = frame_of(big, 1);
  ASSERT_LE(longest.size(), link::kMaxFrame);
  EXPECT_EQ(feed(d, longest).statuses, std::vector{link::DeframeStatus::kFrame});
}

TEST(LinkDeframer, ABodyOneByteLongerThanTheLongestIsOversizedEvenWhenItsCobsFits) {
  // A body of 4 + 250 + 2 bytes is the longest frame; one of 257 bytes with a
  // zero in it encodes to 258 COBS bytes, which fit the receive buffer, and
  // its CRC is good: it must still be discarded as oversized (a payload of
  // 251 bytes is no message), while the 256-byte body with zeros is a frame.
  for (const std::size_t payload : {link::kMaxPayload, link::kMaxPayload + 1}) {
    Bytes body{link::kProtocolVersion, 0x12, 0x34, 0x12};
    for (std::size_t i = 0; i < payload; ++i) body.push_back(static_cast<std::uint8_t>(i % 100 == 50 ? 0 : 0x40 + i % 64));
    const std::uint16_t crc = reference_crc16(body);
    body.push_back(static_cast<std::uint8_t>(crc & 0xFFU));
    body.push_back(static_cast<std::uint8_t>(crc >> 8U));
    Bytes wire = cobs(body);
    ASSERT_EQ(wire.size(), body.size() + 1) << "one code byte per zero-delimited block";
    ASSERT_LE(wire.size(), link::kMaxFrame - 1U) << "the encoding fits the receive buffer";
    wire.push_back(0);
    link::Deframer d;
    const Fed f = feed(d, wire);
    ASSERT_EQ(f.statuses.size(), 1U);
    EXPECT_EQ(f.statuses[0], payload == link::kMaxPayload ? link::DeframeStatus::kFrame : link::DeframeStatus::kOversized)
        << "payload " << payload;
  }
}

}  // namespace

#include "ballwheel/firmware/parameter_store.hpp"

#include <bit>
#include <span>

#include "ballwheel/link/crc.hpp"

namespace ballwheel::firmware {

const char* to_string(ParamOrigin o) {
  switch (o) {
    case ParamOrigin::kDefaults: return "defaults";
    case ParamOrigin::kSlot0: return "slot0";
    case ParamOrigin::kSlot1: return "slot1";
  }
  return "unknown";
}

const char* to_string(LoadDetail d) {
  switch (d) {
    case LoadDetail::kNoValidSlot: return "no_valid_slot";
    case LoadDetail::kLoaded: return "loaded";
    case LoadDetail::kValuesRejected: return "values_rejected";
    case LoadDetail::kNoFlash: return "no_flash";
  }
  return "unknown";
}

namespace {

void put_u16(std::uint8_t* p, std::uint32_t v) {
  p[0] = static_cast<std::uint8_t>(v & 0xFFU);
  p[1] = static_cast<std::uint8_t>((v >> 8U) & 0xFFU);
}
void put_u32(std::uint8_t* p, std::uint32_t v) {
  put_u16(p, v & 0xFFFFU);
  put_u16(p + 2, v >> 16U);
}
std::uint32_t get_u16(const std::uint8_t* p) { return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8U); }
std::uint32_t get_u32(const std::uint8_t* p) { return get_u16(p) | (get_u16(p + 2) << 16U); }

}  // namespace

bool ParameterStore::usable() const {
  return flash_.sector_count() >= 2 && flash_.sector_size() >= record_bytes(kMaxEntries);
}

ParameterStore::Slot ParameterStore::inspect(std::size_t i) {
  Slot slot{};
  std::uint8_t* b = buffer_.data();
  if (!flash_.read(i, 0, std::span<std::uint8_t>(b, kHeaderBytes))) return slot;
  const std::uint32_t count = get_u16(b + 6);
  if (get_u32(b) != kMagic || get_u16(b + 4) != kLayout || count > kMaxEntries) return slot;
  const std::size_t crc_at = kHeaderBytes + count * kEntryBytes;
  if (!flash_.read(i, kHeaderBytes, std::span<std::uint8_t>(b + kHeaderBytes, crc_at + 8 - kHeaderBytes))) return slot;
  if (get_u32(b + crc_at) != link::crc32(std::span<const std::uint8_t>(b, crc_at))) return slot;
  if (get_u32(b + crc_at + 4) != kCommitted) return slot;
  slot.valid = true;
  slot.generation = get_u32(b + 8);
  return slot;
}

bool ParameterStore::decode(LoopSettings<float>& s, std::uint16_t& ignored) const {
  const std::uint8_t* b = buffer_.data();
  const std::uint32_t count = get_u16(b + 6);
  std::array<bool, kParamCount> seen{};
  ignored = 0;
  for (std::uint32_t e = 0; e < count; ++e) {
    const std::uint8_t* p = b + kHeaderBytes + e * kEntryBytes;
    const auto id = static_cast<std::uint16_t>(get_u16(p));
    const float value = std::bit_cast<float>(get_u32(p + 2));
    bool known = false;
    const auto& table = kParameterTable<float>;
    for (std::size_t r = 0; r < kParamCount; ++r) {
      const ParamRow<float>& row = table[r];
      if (row.id != id) continue;
      if (seen[r]) return false;  // the same id twice: not a record this code wrote
      seen[r] = true;
      row.set(s, value);
      known = true;
    }
    if (!known && ignored < 0xFFFFU) ++ignored;
  }
  return true;
}

StoredParameters ParameterStore::load() {
  StoredParameters out{};
  if (!usable()) {
    out.detail = LoadDetail::kNoFlash;
    return out;
  }
  const Slot s0 = inspect(0);
  const Slot s1 = inspect(1);
  if (!s0.valid && !s1.valid) return out;  // defaults, kNoValidSlot
  const std::size_t newest = !s0.valid ? 1U : !s1.valid ? 0U : (s1.generation > s0.generation ? 1U : 0U);
  (void)inspect(newest);  // buffer_ holds the last slot inspected: read the newest again
  LoopSettings<float> loaded{};
  std::uint16_t ignored = 0;
  const bool decoded = decode(loaded, ignored);
  const ParamCheck<float> check = validate(loaded);
  if (!decoded || !check.ok()) {
    out.detail = LoadDetail::kValuesRejected;
    out.rejection = check;
    return out;
  }
  out.settings = loaded;
  out.origin = newest == 0U ? ParamOrigin::kSlot0 : ParamOrigin::kSlot1;
  out.generation = newest == 0U ? s0.generation : s1.generation;
  out.detail = LoadDetail::kLoaded;
  out.ignored_ids = ignored;
  return out;
}

SaveResult ParameterStore::save(const LoopSettings<float>& s) {
  SaveResult r{};
  if (!usable()) return r;
  const Slot s0 = inspect(0);
  const Slot s1 = inspect(1);
  // The target is the slot that does not hold the newest valid set.
  std::size_t target = 0;
  std::uint32_t generation = 1;
  if (s0.valid && s1.valid) {
    target = s1.generation > s0.generation ? 0U : 1U;
    generation = (s1.generation > s0.generation ? s1.generation : s0.generation) + 1U;
  } else if (s0.valid) {
    target = 1;
    generation = s0.generation + 1U;
  } else if (s1.valid) {
    target = 0;
    generation = s1.generation + 1U;
  }

  // The record, then the commit word in a program of its own.
  std::uint8_t* b = buffer_.data();
  put_u32(b, kMagic);
  put_u16(b + 4, kLayout);
  put_u16(b + 6, static_cast<std::uint32_t>(kParamCount));
  put_u32(b + 8, generation);
  const auto& table = kParameterTable<float>;
  for (std::size_t i = 0; i < kParamCount; ++i) {
    const ParamRow<float>& row = table[i];
    std::uint8_t* p = b + kHeaderBytes + i * kEntryBytes;
    put_u16(p, row.id);
    put_u32(p + 2, std::bit_cast<std::uint32_t>(canonical_value(row.get(s))));
  }
  const std::size_t crc_at = kHeaderBytes + kParamCount * kEntryBytes;
  put_u32(b + crc_at, link::crc32(std::span<const std::uint8_t>(b, crc_at)));
  put_u32(b + crc_at + 4, kCommitted);
  const std::size_t total = crc_at + 8;

  if (!flash_.erase(target)) return r;
  for (std::size_t at = 0; at < total; at += 16U) {  // the record's bytes erased: 16 at a time
    std::array<std::uint8_t, 16> chunk{};
    const std::size_t n = total - at < chunk.size() ? total - at : chunk.size();
    if (!flash_.read(target, at, std::span<std::uint8_t>(chunk.data(), n))) return r;
    for (std::size_t i = 0; i < n; ++i) {
      if (chunk[i] != hal::FlashSectors::kErased) return r;
    }
  }
  if (!flash_.program(target, 0, std::span<const std::uint8_t>(b, crc_at + 4))) return r;
  if (!flash_.program(target, crc_at + 4, std::span<const std::uint8_t>(b + crc_at + 4, 4))) return r;

  const Slot written = inspect(target);
  if (!written.valid || written.generation != generation) return r;
  r.ok = true;
  r.slot = static_cast<std::uint8_t>(target);
  r.generation = generation;
  return r;
}

}  // namespace ballwheel::firmware

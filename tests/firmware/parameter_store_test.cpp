// The parameter store (firmware/parameter_store.hpp) on a simulated NOR flash
// (hal/host/simulated_flash.hpp): the flash behaves as silicon does (erased
// bytes read 0xFF, programming only clears bits), a slot's record is the layout
// docs/link.md gives (checked byte by byte against a bit-by-bit CRC-32), boot
// loads the newest valid slot or the defaults and says which, and a power cut
// at every byte of a save, erase included, leaves the next boot with the old
// set or the new one: never a mix, never garbage.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ballwheel/firmware/parameter_store.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/hal/host/simulated_flash.hpp"

namespace {

namespace fw = ballwheel::firmware;
using ballwheel::hal::host::SimulatedFlash;
using fw::LoadDetail;
using fw::LoopSettings;
using fw::ParamOrigin;
using fw::ParameterStore;

constexpr std::size_t kSector = 1024;  // bytes; the record needs 12 + 6 n + 8

std::uint32_t reference_crc32(const std::uint8_t* p, std::size_t n) {
  std::uint32_t c = 0xFFFFFFFFU;
  for (std::size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c & 1U) != 0U ? (c >> 1U) ^ 0xEDB88320U : c >> 1U;
  }
  return ~c;
}
std::uint32_t le16(const std::vector<std::uint8_t>& b, std::size_t at) {
  return static_cast<std::uint32_t>(b[at]) | (static_cast<std::uint32_t>(b[at + 1]) << 8U);
}
std::uint32_t le32(const std::vector<std::uint8_t>& b, std::size_t at) { return le16(b, at) | (le16(b, at + 2) << 16U); }

/// Every row's value equal, bit for bit.
bool same(const LoopSettings<float>& a, const LoopSettings<float>& b) {
  for (const auto& row : fw::kParameterTable<float>) {
    if (std::bit_cast<std::uint32_t>(row.get(a)) != std::bit_cast<std::uint32_t>(row.get(b))) return false;
  }
  return true;
}

/// A valid set that differs from the defaults in every row.
LoopSettings<float> everything_changed() {
  LoopSettings<float> s{};
  for (const auto& row : fw::kParameterTable<float>) {
    row.set(s, row.default_value() == row.maximum ? row.minimum : row.maximum);
  }
  s.gains = {2000.0F, 800.0F, 220.0F, 7.0F};  // stable, and each unlike the default
  // Issue 13's rows: pole placement (the LQR gains at their bounds are stored
  // but not in use, so not checked for stability), and a sinusoid the
  // feasibility check accepts at 0.1 V with 90 % headroom on this model.
  s.law = 1.0F;
  s.reference_amplitude_rad = 0.001F;
  s.reference_frequency_hz = 0.001F;
  EXPECT_TRUE(fw::validate(s).ok());
  for (const auto& row : fw::kParameterTable<float>) EXPECT_NE(row.get(s), row.default_value()) << row.name;
  return s;
}

TEST(SimulatedFlash, BehavesAsNorFlash) {
  SimulatedFlash f(2, 64);
  std::vector<std::uint8_t> b(4);
  ASSERT_TRUE(f.read(0, 0, b));
  EXPECT_EQ(b, (std::vector<std::uint8_t>{0xFF, 0xFF, 0xFF, 0xFF}));  // a new device is erased
  const std::vector<std::uint8_t> v{0xF0, 0x0F, 0x55, 0x00};
  EXPECT_TRUE(f.program(0, 0, v));
  ASSERT_TRUE(f.read(0, 0, b));
  EXPECT_EQ(b, v);
  // Programming can only clear bits: 0xF0 -> 0xFF and 0x00 -> 0x01 would need a
  // 1 where the flash holds a 0; the program fails and each byte ends as the AND.
  const std::vector<std::uint8_t> up{0xFF, 0x0E, 0x55, 0x01};
  EXPECT_FALSE(f.program(0, 0, up));
  ASSERT_TRUE(f.read(0, 0, b));
  EXPECT_EQ(b, (std::vector<std::uint8_t>{0xF0, 0x0E, 0x55, 0x00}));
  EXPECT_EQ(f.set_bit_attempts(), 2U);
  EXPECT_TRUE(f.erase(0));
  ASSERT_TRUE(f.read(0, 0, b));
  EXPECT_EQ(b, (std::vector<std::uint8_t>{0xFF, 0xFF, 0xFF, 0xFF}));
  // Accesses outside the sectors never reach the device.
  EXPECT_FALSE(f.erase(2));
  EXPECT_FALSE(f.program(0, 62, v));
  EXPECT_FALSE(f.read(1, 61, b));
  EXPECT_FALSE(f.read(0, static_cast<std::size_t>(-1), b));
  // A power cut: n bytes complete, then nothing changes and every call fails until power returns.
  f.cut_power_after(2);
  EXPECT_FALSE(f.program(1, 0, v));
  EXPECT_FALSE(f.read(1, 0, b));
  EXPECT_FALSE(f.powered());
  f.restore_power();
  ASSERT_TRUE(f.read(1, 0, b));
  EXPECT_EQ(b[0], 0xF0);
  EXPECT_EQ(b[1], 0x0F);
  EXPECT_EQ(b[2] & 0x55, 0x55);  // the byte under way: some of its bits cleared, none set
  EXPECT_EQ(b[3], 0xFF);
}

TEST(ParameterStore, ANewBoardBootsWithTheDefaultsAndSaysSo) {
  SimulatedFlash f(2, kSector);
  ParameterStore store(f);
  const fw::StoredParameters p = store.load();
  EXPECT_EQ(p.origin, ParamOrigin::kDefaults);
  EXPECT_EQ(p.detail, LoadDetail::kNoValidSlot);
  EXPECT_EQ(p.generation, 0U);
  EXPECT_TRUE(same(p.settings, LoopSettings<float>{}));
  SimulatedFlash small(2, 64);
  EXPECT_EQ(ParameterStore(small).load().detail, LoadDetail::kNoFlash);
  EXPECT_FALSE(ParameterStore(small).save(LoopSettings<float>{}).ok);
  SimulatedFlash one(1, kSector);
  EXPECT_EQ(ParameterStore(one).load().detail, LoadDetail::kNoFlash);
}

TEST(ParameterStore, SavesAlternateSlotsAndBootLoadsTheNewest) {
  SimulatedFlash f(2, kSector);
  ParameterStore store(f);
  const LoopSettings<float> a = everything_changed();
  LoopSettings<float> b{};
  b.arm_max_abs_theta1_rad = 0.1F;
  LoopSettings<float> c{};
  c.saturation_v = 12.0F;
  const fw::SaveResult ra = store.save(a);
  EXPECT_TRUE(ra.ok);
  EXPECT_EQ(ra.slot, 0U);
  EXPECT_EQ(ra.generation, 1U);
  fw::StoredParameters p = ParameterStore(f).load();
  EXPECT_EQ(p.origin, ParamOrigin::kSlot0);
  EXPECT_EQ(p.detail, LoadDetail::kLoaded);
  EXPECT_TRUE(same(p.settings, a));
  const fw::SaveResult rb = store.save(b);
  EXPECT_EQ(rb.slot, 1U);
  EXPECT_EQ(rb.generation, 2U);
  p = ParameterStore(f).load();
  EXPECT_EQ(p.origin, ParamOrigin::kSlot1);
  EXPECT_EQ(p.generation, 2U);
  EXPECT_TRUE(same(p.settings, b));
  const fw::SaveResult rc = store.save(c);
  EXPECT_EQ(rc.slot, 0U);  // over the older slot; the newest stays intact while it is written
  EXPECT_EQ(rc.generation, 3U);
  p = ParameterStore(f).load();
  EXPECT_EQ(p.origin, ParamOrigin::kSlot0);
  EXPECT_TRUE(same(p.settings, c));
  EXPECT_EQ(f.erases(), 3U);
  EXPECT_EQ(f.set_bit_attempts(), 0U);  // every byte programmed was erased first

  // A damaged newest slot: boot takes the other (valid, older) one.
  f.sector(0)[20] ^= 0x04;
  p = ParameterStore(f).load();
  EXPECT_EQ(p.origin, ParamOrigin::kSlot1);
  EXPECT_TRUE(same(p.settings, b));
}

TEST(ParameterStore, TheRecordIsTheDocumentedLayout) {
  SimulatedFlash f(2, kSector);
  ParameterStore store(f);
  const LoopSettings<float> a = everything_changed();
  ASSERT_TRUE(store.save(a).ok);
  const std::vector<std::uint8_t>& s = f.sector(0);
  EXPECT_EQ(std::string(s.begin(), s.begin() + 4), "BWPS");
  EXPECT_EQ(le16(s, 4), 1U);                 // layout
  EXPECT_EQ(le16(s, 6), fw::kParamCount);    // entries
  EXPECT_EQ(le32(s, 8), 1U);                 // generation
  for (std::size_t i = 0; i < fw::kParamCount; ++i) {
    const auto& row = fw::kParameterTable<float>[i];
    EXPECT_EQ(le16(s, 12 + 6 * i), row.id);
    EXPECT_EQ(le32(s, 14 + 6 * i), std::bit_cast<std::uint32_t>(row.get(a))) << row.name;
  }
  const std::size_t crc_at = 12 + 6 * fw::kParamCount;
  EXPECT_EQ(le32(s, crc_at), reference_crc32(s.data(), crc_at));
  EXPECT_EQ(le32(s, crc_at + 4), 0xC0DE5AFEU);  // the commit word, programmed last
  for (std::size_t i = crc_at + 8; i < s.size(); ++i) ASSERT_EQ(s[i], 0xFF) << i;
}

/// hal::FlashSectors over a SimulatedFlash that records every program():
/// where, how many bytes, and the sector as it was just before.
class RecordingFlash final : public ballwheel::hal::FlashSectors {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  RecordingFlash(std::size_t sectors, std::size_t size) : FlashSectors(sectors, size), inner(sectors, size) {}
  struct Program {
    std::size_t sector;
    std::size_t offset;
    std::size_t size;
    std::vector<std::uint8_t> before;
  };
  SimulatedFlash inner;
  std::vector<Program> programs;

 private:
  bool do_erase(std::size_t s) override { return inner.erase(s); }
  bool do_program(std::size_t s, std::size_t offset, std::span<const std::uint8_t> bytes) override {
    programs.push_back({s, offset, bytes.size(), inner.sector(s)});
    return inner.program(s, offset, bytes);
  }
  bool do_read(std::size_t s, std::size_t offset, std::span<std::uint8_t> out) override {
    return inner.read(s, offset, out);
  }
};

TEST(ParameterStore, TheCommitWordIsProgrammedLastInAProgramOfItsOwnOverTheFinishedRecord) {
  // The ordering the store documents, checked directly (the CRC alone already
  // rejects every partial record, so the power-cut tests cannot see it): no
  // program() touches the commit word before the last one, which writes only
  // those 4 bytes, when every byte before them (header, values, CRC) already
  // holds what the slot ends with.
  RecordingFlash f(2, kSector);
  const std::size_t commit_at = 12 + 6 * fw::kParamCount + 4;
  for (const LoopSettings<float>& s : {everything_changed(), LoopSettings<float>{}, everything_changed()}) {
    f.programs.clear();
    const fw::SaveResult r = ParameterStore(f).save(s);
    ASSERT_TRUE(r.ok);
    SCOPED_TRACE("slot " + std::to_string(r.slot));
    ASSERT_GE(f.programs.size(), 2U);
    const RecordingFlash::Program& last = f.programs.back();
    EXPECT_EQ(last.sector, r.slot);
    EXPECT_EQ(last.offset, commit_at);
    EXPECT_EQ(last.size, 4U);
    for (std::size_t i = 0; i + 1 < f.programs.size(); ++i) {
      EXPECT_LE(f.programs[i].offset + f.programs[i].size, commit_at) << "program " << i << " reaches the commit word";
    }
    const std::vector<std::uint8_t>& final_bytes = f.inner.sector(r.slot);
    ASSERT_GE(last.before.size(), commit_at);
    EXPECT_TRUE(std::equal(final_bytes.begin(), final_bytes.begin() + static_cast<std::ptrdiff_t>(commit_at),
                           last.before.begin()))
        << "the record was not complete when its commit word was programmed";
    EXPECT_EQ(le32(final_bytes, commit_at), 0xC0DE5AFEU);
  }
}

/// Writes a record by hand into sector 0 (valid CRC and commit word).
void write_record(SimulatedFlash& f, const std::vector<std::pair<std::uint16_t, float>>& entries) {
  std::vector<std::uint8_t> r{'B', 'W', 'P', 'S', 1, 0, static_cast<std::uint8_t>(entries.size()), 0, 9, 0, 0, 0};
  for (const auto& [id, v] : entries) {
    const std::uint32_t bits = std::bit_cast<std::uint32_t>(v);
    for (const std::uint32_t x : {id & 0xFFU, static_cast<std::uint32_t>(id) >> 8U, bits & 0xFFU,
                                  (bits >> 8U) & 0xFFU, (bits >> 16U) & 0xFFU, bits >> 24U}) {
      r.push_back(static_cast<std::uint8_t>(x));
    }
  }
  const std::uint32_t crc = reference_crc32(r.data(), r.size());
  for (const std::uint32_t v : {crc, 0xC0DE5AFEU}) {
    for (int k = 0; k < 4; ++k) r.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
  }
  ASSERT_TRUE(f.erase(0));
  ASSERT_TRUE(f.program(0, 0, r));
}

TEST(ParameterStore, StoredSetsSurviveUpgradesById) {
  SimulatedFlash f(2, kSector);
  // An id this image does not know (an older image's, since retired) is
  // ignored; a parameter the record lacks (added since) keeps its default.
  write_record(f, {{8, 0.12F}, {999, 1.0F}, {5, 18.0F}});
  fw::StoredParameters p = ParameterStore(f).load();
  EXPECT_EQ(p.detail, LoadDetail::kLoaded);
  EXPECT_EQ(p.generation, 9U);
  EXPECT_EQ(p.ignored_ids, 1U);
  LoopSettings<float> expected{};
  expected.arm_max_abs_theta1_rad = 0.12F;
  expected.saturation_v = 18.0F;
  EXPECT_TRUE(same(p.settings, expected));
  // A value this image's table refuses (a range narrowed since): the defaults, and why.
  write_record(f, {{6, 480.0F}});
  p = ParameterStore(f).load();
  EXPECT_EQ(p.origin, ParamOrigin::kDefaults);
  EXPECT_EQ(p.detail, LoadDetail::kValuesRejected);
  EXPECT_EQ(p.rejection.id, 6U);
  EXPECT_EQ(p.rejection.error, fw::ParamError::kAboveMaximum);
  EXPECT_TRUE(same(p.settings, LoopSettings<float>{}));
  // The same id twice is not a record this code writes.
  write_record(f, {{8, 0.12F}, {8, 0.13F}});
  EXPECT_EQ(ParameterStore(f).load().detail, LoadDetail::kValuesRejected);
}

TEST(ParameterStore, ARecordWithAGoodCrcButNoCommitWordIsNotLoaded) {
  // The commit word is what says the save finished: a record whose CRC is
  // good but whose commit word is still erased, or holds another value, is not
  // a slot to boot from.
  SimulatedFlash f(2, kSector);
  const std::size_t commit_at = 12 + 6 * 2 + 4;
  for (const std::uint32_t word : {0xFFFFFFFFU, 0xC0DE5AFFU, 0x00000000U}) {
    write_record(f, {{8, 0.12F}, {5, 18.0F}});
    ASSERT_EQ(ParameterStore(f).load().detail, LoadDetail::kLoaded);
    // Programming only clears bits: rewrite the sector with the other word.
    std::vector<std::uint8_t> bytes(f.sector(0).begin(), f.sector(0).begin() + static_cast<std::ptrdiff_t>(commit_at + 4));
    for (std::size_t k = 0; k < 4; ++k) bytes[commit_at + k] = static_cast<std::uint8_t>(word >> (8U * k));
    ASSERT_TRUE(f.erase(0));
    ASSERT_TRUE(f.program(0, 0, bytes));
    const fw::StoredParameters p = ParameterStore(f).load();
    EXPECT_EQ(p.detail, LoadDetail::kNoValidSlot) << std::hex << word;
    EXPECT_EQ(p.origin, ParamOrigin::kDefaults);
  }
}

/// The flash state before a save, and the set it holds (what boot gives).
struct Start {
  const char* name;
  std::vector<LoopSettings<float>> saved;  ///< saves done beforehand
};

TEST(ParameterStore, APowerCutAtEveryByteOfASaveLeavesTheOldSetOrTheNew) {
  const LoopSettings<float> a = everything_changed();
  LoopSettings<float> b{};
  b.velocity_filter_cutoff_hz = 30.0F;
  b.model.ball_mass_kg = 0.05F;
  LoopSettings<float> next{};
  next.normal_force_margin_n = 0.05F;
  next.gains = {1500.0F, 700.0F, 200.0F, 6.5F};
  const std::vector<Start> starts = {
      {"a new board (old set: the defaults)", {}},
      {"one valid slot (old set: a)", {a}},
      {"two valid slots (old set: b, the newest; a is overwritten)", {a, b}},
      {"two valid slots the other way round", {a, b, a}},
  };
  std::size_t cuts = 0, old_sets = 0, new_sets = 0;
  for (const Start& st : starts) {
    SCOPED_TRACE(st.name);
    SimulatedFlash base(2, kSector, 3);
    for (const auto& s : st.saved) ASSERT_TRUE(ParameterStore(base).save(s).ok);
    const fw::StoredParameters before = ParameterStore(base).load();
    // The byte operations of an uninterrupted save: the sector's erase and the record.
    SimulatedFlash probe(base.contents());
    const std::uint64_t ops0 = probe.byte_operations();
    ASSERT_TRUE(ParameterStore(probe).save(next).ok);
    const std::uint64_t total = probe.byte_operations() - ops0;
    EXPECT_EQ(total, kSector + ParameterStore::record_bytes(fw::kParamCount));
    for (std::uint64_t k = 0; k <= total; ++k) {
      SimulatedFlash f(base.contents(), k);
      f.cut_power_after(k);
      const bool saved = ParameterStore(f).save(next).ok;
      EXPECT_EQ(saved, k == total) << k;
      f.restore_power();  // the next boot
      const fw::StoredParameters p = ParameterStore(f).load();
      const bool is_old = same(p.settings, before.settings) && p.origin == before.origin;
      const bool is_new = same(p.settings, next) && p.detail == LoadDetail::kLoaded;
      ASSERT_TRUE(is_old || is_new) << "cut after " << k << " of " << total << " byte operations";
      if (k == total) {
        EXPECT_TRUE(is_new);
      }
      // The next save after the cut works, and boot then has it.
      ASSERT_TRUE(ParameterStore(f).save(b).ok) << k;
      EXPECT_TRUE(same(ParameterStore(f).load().settings, b)) << k;
      ++cuts;
      old_sets += is_old ? 1U : 0U;
      new_sets += is_new ? 1U : 0U;
    }
  }
  RecordProperty("power_cuts", static_cast<int>(cuts));
  RecordProperty("boots_with_old_set", static_cast<int>(old_sets));
  RecordProperty("boots_with_new_set", static_cast<int>(new_sets));
  std::printf("power cuts: %zu (old set %zu, new set %zu)\n", cuts, old_sets, new_sets);
  EXPECT_EQ(cuts, old_sets + new_sets);
}

// The board's sector is 128 KB: the same over its erase, sampled every 509
// bytes, and every byte of the record.
TEST(ParameterStore, APowerCutInA128KSectorSaveLeavesTheOldSetOrTheNew) {
  constexpr std::size_t kBig = 128 * 1024;
  SimulatedFlash base(2, kBig, 5);
  const LoopSettings<float> a = everything_changed();
  ASSERT_TRUE(ParameterStore(base).save(a).ok);
  LoopSettings<float> next{};
  next.arm_max_abs_theta1_rad = 0.1F;
  const std::uint64_t total = kBig + ParameterStore::record_bytes(fw::kParamCount);
  std::size_t cuts = 0;
  for (std::uint64_t k = 0; k <= total; k += k < kBig ? 509U : 1U) {
    SimulatedFlash f(base.contents(), k);
    f.cut_power_after(k);
    (void)ParameterStore(f).save(next);
    f.restore_power();
    const fw::StoredParameters p = ParameterStore(f).load();
    ASSERT_TRUE(same(p.settings, a) || same(p.settings, next)) << k;
    ++cuts;
  }
  RecordProperty("power_cuts", static_cast<int>(cuts));
}

}  // namespace

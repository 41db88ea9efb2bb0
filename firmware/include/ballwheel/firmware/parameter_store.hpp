#pragma once
// The parameters in flash: two slots, one per sector of a hal::FlashSectors,
// each a self-contained record with a save counter (generation) and a CRC-32
// (docs/link.md has the layout):
//
//   magic "BWPS" | layout u16 | count u16 | generation u32 | count x (id u16, value f32) | CRC-32 | commit u32
//
// save() writes the new set into the slot that does not hold the newest valid
// set: erase, program the record, then the commit word, then read it back. The
// other slot is never touched, so a power cut at any byte of a save leaves
// either the old set (the untouched slot, still the newest valid one) or the
// new one (complete, CRC and commit word good): never a mix, never garbage.
// load() (boot) takes the newest valid slot; without one, or when its values
// do not pass this image's validate() (an upgrade that narrowed a range), the
// defaults, and says which (Hello reports it). Values are stored by stable id:
// an id this image does not know is ignored, a parameter the slot lacks keeps
// its default.
//
// Calling context: thread mode or start-up, with the loop not balancing
// (save() erases a sector: about 1-2 s on the STM32F4, hal/flash.hpp). No
// heap, no exceptions; the record buffer is a member, not on the stack.

#include <array>
#include <cstddef>
#include <cstdint>

#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/hal/flash.hpp"

namespace ballwheel::firmware {

/// Where a parameter set came from. The numbers are link::ParamSource's.
enum class ParamOrigin : std::uint8_t { kDefaults = 0, kSlot0 = 1, kSlot1 = 2 };

/// Why load() chose what it chose (Hello::param_load_detail).
enum class LoadDetail : std::uint8_t {
  kNoValidSlot = 0,     ///< neither slot holds a valid record (new board, or both damaged): defaults
  kLoaded = 1,          ///< the newest valid slot
  kValuesRejected = 2,  ///< the newest valid slot's values fail this image's validate(): defaults
  kNoFlash = 3,         ///< the flash has too few or too small sectors for two slots: defaults
};

[[nodiscard]] const char* to_string(ParamOrigin o);
[[nodiscard]] const char* to_string(LoadDetail d);

struct StoredParameters {
  LoopSettings<float> settings{};
  ParamOrigin origin = ParamOrigin::kDefaults;
  std::uint32_t generation = 0;      ///< the slot's save counter (0: defaults)
  LoadDetail detail = LoadDetail::kNoValidSlot;
  std::uint16_t ignored_ids = 0;     ///< stored ids this image does not know
  ParamCheck<float> rejection{};     ///< kValuesRejected: the first offending value
};

struct SaveResult {
  bool ok = false;
  std::uint8_t slot = 0;          ///< the slot written (0 or 1)
  std::uint32_t generation = 0;   ///< its save counter
};

class ParameterStore {
 public:
  static constexpr std::uint32_t kMagic = 0x5350'5742U;  ///< "BWPS" little-endian
  static constexpr std::uint16_t kLayout = 1;
  static constexpr std::uint32_t kCommitted = 0xC0DE'5AFEU;
  static constexpr std::size_t kHeaderBytes = 12;
  static constexpr std::size_t kEntryBytes = 6;
  static constexpr std::size_t kMaxEntries = 64;  ///< room to grow the table
  static constexpr std::size_t kMaxRecordBytes = kHeaderBytes + kMaxEntries * kEntryBytes + 8;
  static_assert(kParamCount <= kMaxEntries);

  /// The record of a set of kParamCount values [bytes].
  [[nodiscard]] static constexpr std::size_t record_bytes(std::size_t entries) {
    return kHeaderBytes + entries * kEntryBytes + 8;
  }

  /// Uses sectors 0 and 1 of `flash`.
  explicit ParameterStore(hal::FlashSectors& flash) : flash_(flash) {}

  /// The set to boot with (see above).
  [[nodiscard]] StoredParameters load();

  /// Writes `s` (which the caller has validated) into the other slot. On
  /// false the previous slots are as they were.
  SaveResult save(const LoopSettings<float>& s);

 private:
  struct Slot {
    bool valid = false;
    std::uint32_t generation = 0;
  };
  [[nodiscard]] bool usable() const;
  /// Reads slot i into buffer_ and checks magic, layout, count, CRC and commit.
  Slot inspect(std::size_t i);
  /// Decodes buffer_ (a valid record) into settings; false on a duplicate id.
  bool decode(LoopSettings<float>& s, std::uint16_t& ignored) const;

  hal::FlashSectors& flash_;
  std::array<std::uint8_t, kMaxRecordBytes> buffer_{};
};

}  // namespace ballwheel::firmware

#pragma once
// The virtual rig's own messages (ballwheel-sim rig, docs/dashboard.md): what
// a hand does to the simulated ball and what the simulated hardware does
// wrong, asked for over the board's link. Only the rig serves them: a board
// (app::Application without an extension, or with the PIL server) answers
// RigAction with Nack kUnknownMessage, so no tool can do this to real
// hardware by mistake.
//
//   RigAction  -------------------------> applied right after the next tick's sample
//              <------------------------- RigActionAck (status, the tick, a line of text)
//
// Host only; the layouts are link/wire.hpp's, like every other message.

#include <cstdint>
#include <string_view>

#include "ballwheel/link/messages.hpp"

namespace ballwheel::sim::rig {

/// RigAction::action.
enum class Action : std::uint8_t {
  kPlace = 1,        ///< the hand puts the ball at value [rad] at rest and holds it until the loop balances
  kTap = 2,          ///< the ball's angular velocity jumps by value [rad/s] (NaN: the scenario's tap, as the paper's at 7.6 s)
  kInjectFault = 3,  ///< fault number `index` of fault_names() from now on (the scenario's faults.* values)
  kClearFaults = 4,  ///< every injected fault off
  kStatus = 5,       ///< nothing changes; the ack says the rig's state
};
inline constexpr std::uint8_t kActionCount = 5;

/// RigActionAck::status.
enum class ActionStatus : std::uint8_t {
  kDone = 0,
  kRefused = 1,  ///< nothing changed; detail says why
};

struct RigAction {
  static constexpr link::MessageId kId = link::MessageId::kRigAction;
  std::uint8_t action = 0;  ///< Action
  std::uint8_t index = 0;   ///< kInjectFault: which fault
  float value = 0.0F;       ///< kPlace: theta1 [rad]; kTap: the jump of theta1_dot [rad/s]
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.action);
    v(s.index);
    v(s.value);
  }
  friend constexpr bool operator==(const RigAction&, const RigAction&) = default;
};

struct RigActionAck {
  static constexpr link::MessageId kId = link::MessageId::kRigActionAck;
  std::uint16_t request_sequence = 0;
  std::uint8_t action = 0;  ///< Action
  std::uint8_t status = 0;  ///< ActionStatus
  std::uint32_t tick = 0;   ///< the loop's tick after which it was applied
  std::uint32_t late_ticks = 0;  ///< ticks the rig ran more than one period late since it started
  bool held = false;        ///< the hand holds the ball now
  link::Text<160> detail{}; ///< what was done or why not; kStatus: the faults one can inject, "name,name,..."
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.action);
    v(s.status);
    v(s.tick);
    v(s.late_ticks);
    v(s.held);
    v(s.detail);
  }
  friend constexpr bool operator==(const RigActionAck&, const RigActionAck&) = default;
};
static_assert(link::max_payload_size<RigActionAck>() <= link::kMaxPayload);

/// The faults a rig can inject (kInjectFault's index), the names of their
/// faults.* keys without "_time_s".
inline constexpr std::string_view kFaultNames[] = {"adc_rail",     "adc_stuck",      "adc_timeout", "ball_jump",
                                                   "noise_burst",  "encoder_jump",   "encoder_missed",
                                                   "dac_stuck",    "weak_amplifier", "overrun"};
inline constexpr std::uint8_t kFaultCount = sizeof(kFaultNames) / sizeof(kFaultNames[0]);

}  // namespace ballwheel::sim::rig

namespace ballwheel::sim::rig {

/// The index of a fault's name in kFaultNames, or kFaultCount if none.
[[nodiscard]] constexpr std::uint8_t fault_index(std::string_view name) {
  for (std::uint8_t i = 0; i < kFaultCount; ++i) {
    if (kFaultNames[i] == name) return i;
  }
  return kFaultCount;
}

}  // namespace ballwheel::sim::rig

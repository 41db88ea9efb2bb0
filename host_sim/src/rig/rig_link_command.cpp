#include "rig_link_command.hpp"

#include <charconv>
#include <cmath>
#include <iostream>
#include <limits>
#include <stdexcept>

#include "ballwheel/sim/input_checks.hpp"
#include "ballwheel/sim/link_client.hpp"
#include "ballwheel/sim/link_transport.hpp"
#include "ballwheel/sim/rig/rig_messages.hpp"

namespace ballwheel::sim::rig {

namespace {

float number(const std::string& text, const char* what) {
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(v)) {
    throw std::invalid_argument(std::string("rig: ") + what + " " + quote_input(text) + " is not a finite number");
  }
  return static_cast<float>(v);
}

RigAction parse(const std::vector<std::string>& w) {
  const auto arity = [&](std::size_t lo, std::size_t hi) {
    if (w.size() < lo + 1 || w.size() > hi + 1) throw std::invalid_argument("rig " + w[0] + ": wrong number of arguments");
  };
  RigAction a{};
  if (w.empty()) throw std::invalid_argument("rig: name an action: place THETA1, tap [RAD_S], fault NAME, clear, status");
  if (w[0] == "place") {
    arity(1, 1);
    a.action = static_cast<std::uint8_t>(Action::kPlace);
    a.value = number(w[1], "theta1 [rad]");
  } else if (w[0] == "tap") {
    arity(0, 1);
    a.action = static_cast<std::uint8_t>(Action::kTap);
    a.value = w.size() > 1 ? number(w[1], "the jump of theta1_dot [rad/s]") : std::numeric_limits<float>::quiet_NaN();
  } else if (w[0] == "fault") {
    arity(1, 1);
    a.action = static_cast<std::uint8_t>(Action::kInjectFault);
    a.index = fault_index(w[1]);
    if (a.index >= kFaultCount) {
      std::string names;
      for (const auto n : kFaultNames) names += (names.empty() ? "" : ", ") + std::string(n);
      throw std::invalid_argument("rig fault " + quote_input(w[1]) + ": one of " + names);
    }
  } else if (w[0] == "clear") {
    arity(0, 0);
    a.action = static_cast<std::uint8_t>(Action::kClearFaults);
  } else if (w[0] == "status") {
    arity(0, 0);
    a.action = static_cast<std::uint8_t>(Action::kStatus);
  } else {
    throw std::invalid_argument("rig: unknown action " + quote_input(w[0]) + " (place, tap, fault, clear, status)");
  }
  return a;
}

}  // namespace

CLI::App* add_rig_link_command(CLI::App& app, RigLinkOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "rig", "the virtual rig's hand and switches: place THETA1 | tap [RAD_S] | fault NAME | clear | status "
             "(a board refuses them)");
  cmd->add_option("words", o.words, "the action and its argument")->required();
  cmd->add_option("--port", o.port, "tcp:HOST:PORT of ballwheel-sim rig")->required();
  cmd->add_option("--timeout", o.timeout_text, "how long any answer may take [ms], 10..60000 (default 2000)");
  return cmd;
}

int run_rig_link_command(const RigLinkOptions& o) {
  const RigAction a = parse(o.words);
  const std::chrono::milliseconds timeout(parse_integer_option(o.timeout_text, "--timeout", 10, 60000));
  const std::unique_ptr<Transport> t = open_transport(o.port, 0, timeout);
  LinkClient c(*t, timeout);
  (void)c.connect();
  const Answer<RigActionAck> r = c.request<RigActionAck>(a);
  if (const auto* n = std::get_if<link::Nack>(&r)) {
    std::cerr << "ballwheel-link: refused: rig " << o.words[0] << ": " << nack_text(*n)
              << (n->reason == static_cast<std::uint8_t>(link::NackReason::kUnknownMessage)
                      ? " (this board is not the virtual rig: no rig actions on hardware)"
                      : "")
              << "\n";
    return 3;
  }
  const auto& ack = std::get<RigActionAck>(r);
  if (ack.status != static_cast<std::uint8_t>(ActionStatus::kDone)) {
    std::cerr << "ballwheel-link: refused: rig " << o.words[0] << ": " << printable_line(ack.detail.view()) << "\n";
    return 3;
  }
  std::cout << "rig " << o.words[0] << ": " << printable_line(ack.detail.view()) << " (after tick " << ack.tick
            << "; ball " << (ack.held ? "held" : "free") << "; " << ack.late_ticks << " late ticks so far)\n";
  return 0;
}

}  // namespace ballwheel::sim::rig

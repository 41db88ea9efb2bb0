#pragma once
// The command lines' first words (ballwheel-sim, ballwheel-link): CLI11
// reports an unknown subcommand as "A subcommand is required"; this names the
// word that is not one, with the subcommands there are, also under a
// subcommand that has its own (identify's sensor, motor, friction; params's
// list, get, ...).
//
// Host only.

#include <CLI/CLI.hpp>

#include <optional>
#include <string>
#include <string_view>

#include "ballwheel/sim/input_checks.hpp"

namespace ballwheel::sim {

/// The message for the first word of argv that should name a subcommand of
/// its level and does not, or nullopt (options, and words past the last level
/// with subcommands, are left to CLI11).
[[nodiscard]] inline std::optional<std::string> unknown_subcommand(const CLI::App& app, int argc, char** argv,
                                                                   std::string_view program) {
  const CLI::App* level = &app;
  for (int i = 1; i < argc; ++i) {
    const auto subs = level->get_subcommands([](const CLI::App*) { return true; });
    if (subs.empty()) return std::nullopt;
    const std::string_view word = argv[i];
    if (word.empty() || word.front() == '-') return std::nullopt;
    std::string known;
    const CLI::App* next = nullptr;
    for (const CLI::App* sub : subs) {
      if (sub->get_name() == word) next = sub;
      known += (known.empty() ? "" : ", ") + sub->get_name();
    }
    if (next == nullptr) {
      const std::string where = level == &app ? "" : " of " + level->get_name();
      return "unknown subcommand " + quote_input(word, 40) + where + " (one of: " + known + "; " + std::string(program) +
             " --help)";
    }
    level = next;
  }
  return std::nullopt;
}

}  // namespace ballwheel::sim

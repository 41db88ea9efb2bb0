#pragma once
// ballwheel-link rig place THETA1 | tap [RAD_S] | fault NAME | clear | status --port PORT:
// the virtual rig's actions (rig_messages.hpp) from the command line. A board
// refuses them (exit 3, "not the virtual rig").
#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace ballwheel::sim::rig {

struct RigLinkOptions {
  std::string port;
  std::string timeout_text = "2000";
  std::vector<std::string> words;  ///< the action and its argument
};

CLI::App* add_rig_link_command(CLI::App& app, RigLinkOptions& o);
/// 0 done, 3 refused (by the rig, or by a board that has no rig actions);
/// throws std::invalid_argument on bad input, LinkError when the link fails.
int run_rig_link_command(const RigLinkOptions& o);

}  // namespace ballwheel::sim::rig

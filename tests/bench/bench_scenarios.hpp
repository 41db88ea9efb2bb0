#pragma once
// The workloads the benchmarks and the callgrind driver share.
//
// "All sensor models on" (firmware mode): the 12-bit ball ADC and the 8000-count
// encoder with quantization (the default), Gaussian ball-sensor noise of
// 5e-4 rad, tick jitter of +-20 us and a one-tick output delay, on the paper's
// experiment (host_sim/scenarios/paper_experiment.toml:
// theta1(0) = -0.08 rad, theta2(0) = 0.08 rad, 10 s, a 0.3 rad/s tap at 7.6 s).
#include <string>
#include <vector>

#include "ballwheel/sim/scenario.hpp"

namespace ballwheel::bench {

inline const std::string kPaperExperiment = std::string(BALLWHEEL_SCENARIO_DIR) + "/paper_experiment.toml";

inline const std::vector<std::string>& all_sensor_models_on() {
  static const std::vector<std::string> sets = {
      "sensors.ball_noise_std_rad=5e-4", "timing.tick_jitter_s=2e-5", "actuator.output_delay_ticks=1"};
  return sets;
}

/// The paper's experiment in firmware mode with all sensor models on.
inline sim::Scenario paper_experiment_all_sensors() { return sim::load_scenario(kPaperExperiment, all_sensor_models_on()); }

/// The same work as tests/peer/scipy_paper_experiment.py: sampled mode.
inline sim::Scenario paper_experiment_sampled() {
  return sim::load_scenario(kPaperExperiment, {"run.mode=sampled"});
}

}  // namespace ballwheel::bench

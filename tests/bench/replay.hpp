#pragma once
// The loop on the host HAL without the integrator: the plant's true angles of a
// simulated run (the paper's experiment, all sensor models on) replayed into
// hal/host's SimulatedPeripherals, one tick after another, so that the loop
// sees exactly the codes it sees in the simulator and stays balancing. Used by
// the tick benchmark and the callgrind driver.
#include <cstddef>
#include <optional>
#include <vector>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/hal/host/simulated_peripherals.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "bench_scenarios.hpp"

namespace ballwheel::bench {

class TickReplay {
 public:
  TickReplay() : scenario_(paper_experiment_all_sensors()), cfg_(sim::loop_config(scenario_)) {
    const sim::RunResult r = sim::simulate(scenario_);
    for (const sim::Row& row : r.rows) {
      if (row.event == sim::RowEvent::kTick) angles_.push_back({row.x[model::kTheta1], row.x[model::kTheta2]});
    }
    restart();
  }

  /// A fresh board and loop at the start of the recorded run.
  void restart() {
    hw_.emplace(cfg_.board, scenario_.sensors);
    loop_.emplace(*hw_, cfg_);
    loop_->arm();
    next_ = 0;
  }

  /// One tick as the simulator does it (latch, tick, read the drive); false at
  /// the end of the recording (call restart()).
  bool tick(hal::host::MotorDrive& drive) {
    if (next_ == angles_.size()) return false;
    const auto& a = angles_[next_++];
    hw_->begin_tick(a[0], a[1]);
    loop_->tick();
    drive = hw_->motor_drive();
    return true;
  }

  [[nodiscard]] std::size_t length() const { return angles_.size(); }
  [[nodiscard]] const firmware::ControlLoop& loop() const { return *loop_; }

 private:
  sim::Scenario scenario_;
  firmware::LoopConfig cfg_;
  std::vector<std::array<double, 2>> angles_;
  std::optional<hal::host::SimulatedPeripherals> hw_;
  std::optional<firmware::ControlLoop> loop_;
  std::size_t next_ = 0;
};

}  // namespace ballwheel::bench

// docs/simulator.md's key table is what `ballwheel-sim keys` prints, row for
// row: the loop's rows come from the parameter table, so a changed row cannot
// leave the page behind.
#include <gtest/gtest.h>

#include <string>

#include "cli_runner.hpp"

namespace {

TEST(KeysDoc, SimulatorMdHoldsTheTableKeysPrints) {
  const simtest::cli::Outcome o = simtest::cli::run("keys");
  ASSERT_EQ(o.exit_code, 0) << o.err;
  ASSERT_NE(o.out.find("| `controller.model.gravity_m_s2` |"), std::string::npos);
  const std::string doc = simtest::cli::slurp(BALLWHEEL_SIMULATOR_DOC);
  EXPECT_NE(doc.find(o.out), std::string::npos)
      << "docs/simulator.md's key table differs from `ballwheel-sim keys`; replace it with:\n" << o.out;
}

}  // namespace

#pragma once
// Measured numbers a test records next to its verdict (RecordProperty), in a
// format that keeps small values: ctest --output-junit and --gtest_output=json
// carry them, so a tolerance's margin can be read off any run.
#include <cstdio>
#include <string>

namespace ballwheel::test {

inline std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace ballwheel::test

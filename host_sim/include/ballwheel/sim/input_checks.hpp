#pragma once
// Untrusted input: the checks every command applies to what it reads (scenario
// files, --set values, options, shard files from other machines) and the one
// way an error message shows that input.
//
// For the engineers adding keys or subcommands: a key's range is
// check_range(); an option's integer is parse_integer_option(); a file is
// read_input_file() (bounded, regular files only, errno in words); TOML text
// is checked with check_toml_nesting() before toml++ sees it; anything the
// user typed or a file held is shown with quote_input() (quoted, control
// characters escaped, truncated), and ScenarioError passes its whole message
// through printable_line(), so an error is always one printable line.
//
// Host only.

#include <cstddef>
#include <cstdint>
#include <climits>
#include <stdexcept>
#include <string>
#include <string_view>

namespace ballwheel::sim {

/// `text` as printable ASCII on one line: every byte outside 0x20..0x7E
/// (newline, ESC, NUL, DEL, any non-ASCII byte) becomes \xNN; at most
/// max_chars characters, then "..." and the input's length in bytes.
[[nodiscard]] std::string printable_line(std::string_view text, std::size_t max_chars = 600);

/// A piece of input inside a message: printable_line() of it, shorter, in
/// single quotes: quote_input("a\nb") is 'a\x0ab'.
[[nodiscard]] std::string quote_input(std::string_view raw, std::size_t max_chars = 64);

/// Bad input: what() is one printable line, "<key>: <reason>" (or
/// "<file>:<line>:<col>: <reason>" for a file that is not valid TOML). The
/// key and the reason pass through printable_line(), so a key or value read
/// from input can never put a control character or a NUL into the message.
class ScenarioError : public std::runtime_error {
 public:
  ScenarioError(const std::string& key, const std::string& reason);
  [[nodiscard]] const std::string& key() const { return key_; }

 private:
  std::string key_;
};

/// Requires min <= v <= max (v finite). Throws ScenarioError(key, "must be in
/// MIN..MAX UNIT[, WHY] (got V)"). For a key's range: the values a real rig
/// (or a meaningful simulation of one) can have.
void check_range(const std::string& key, double v, double min, double max, std::string_view unit,
                 std::string_view why = {});

/// A decimal integer option ("--seed", "--runs", ...): digits only (no sign,
/// no spaces, no exponent), in min..max. Throws ScenarioError(option, ...).
[[nodiscard]] std::uint64_t parse_integer_option(std::string_view text, const std::string& option,
                                                 std::uint64_t min, std::uint64_t max);

/// Reads a whole regular file of at most max_bytes. Throws ScenarioError(path,
/// reason): no such file, permission denied, a directory or other non-regular
/// file, too long, a read error (each in words).
[[nodiscard]] std::string read_input_file(const std::string& path, std::size_t max_bytes,
                                          std::string_view what);

/// How deeply TOML text nests tables, inline tables and arrays (a header
/// [a.b.c] and a key a.b.c are 3 deep, an array in it one more). Conservative:
/// never less than toml++ would build. Sets *line to the first line deeper
/// than `limit` (or, if none is, to the deepest).
[[nodiscard]] std::size_t toml_nesting_depth(std::string_view text, std::size_t* line = nullptr,
                                             std::size_t limit = SIZE_MAX);

/// Limits of scenario input: longer than any real scenario needs, far below
/// what would overflow a parser's stack.
inline constexpr std::size_t kMaxScenarioFileBytes = 256 * 1024;
inline constexpr std::size_t kMaxSetValueBytes = 16 * 1024;
inline constexpr std::size_t kMaxTomlNesting = 8;  ///< real scenarios: 3 (controller.model.*)

/// Throws ScenarioError(where, ...) if text is nested deeper than kMaxTomlNesting.
void check_toml_nesting(std::string_view text, const std::string& where);

}  // namespace ballwheel::sim

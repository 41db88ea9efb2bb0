#pragma once
// A CSV file from another machine (a rig's log from `ballwheel-link record`, a
// calibration table, another simulator's trajectory.csv), read as untrusted
// input: every field is checked, and a file that breaks a rule is refused with
// one line naming the file, the line and the rule.
//
// Format: lines separated by \n (a \r before it is dropped); blank lines and
// lines that start with '#' are skipped; the first other line is the header: unique column
// names of letters, digits and '_', '.', '-' (at most 64 characters each); then
// one row per line with exactly as many fields. A field may be double-quoted
// ("" inside is a quote); it holds printable ASCII only. Limits: 256 MiB, 1024
// columns, 10^7 rows (counted before any row is read: a longer file is refused
// at once), 1024 characters per field. The table keeps the file's text and
// where each row starts (about the file's size in memory, not a string per
// field). Numbers are read only from the columns a command uses (number()),
// each field then a finite decimal number as std::from_chars reads it (no
// hex, no inf or nan, no spaces).
//
// Host only.

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace ballwheel::sim {

/// A CSV that breaks one of the rules above: bad input (exit code 2).
class CsvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class CsvTable {
 public:
  /// Reads and checks path. Throws CsvError.
  static CsvTable read(const std::string& path);
  /// The same from text (name for the messages).
  static CsvTable parse(std::string_view text, const std::string& name);

  [[nodiscard]] const std::string& name() const { return name_; }
  [[nodiscard]] const std::vector<std::string>& columns() const { return header_; }
  [[nodiscard]] std::size_t rows() const { return row_begin_.size(); }
  [[nodiscard]] bool has(std::string_view column) const { return index(column) >= 0; }
  /// Every value of a column as a finite number; throws CsvError naming the
  /// file, the line and the column for a field that is not one, or for a
  /// column the file does not have.
  [[nodiscard]] std::vector<double> number(std::string_view column) const;
  /// The first of the candidates the file has ("" if none).
  [[nodiscard]] std::string first_of(const std::vector<std::string>& candidates) const;

 private:
  [[nodiscard]] int index(std::string_view column) const;
  static CsvTable parse_owned(std::string&& text, const std::string& name);

  std::string name_;
  std::vector<std::string> header_;
  std::string text_;                     ///< the file, as read
  std::vector<std::uint32_t> row_begin_;  ///< where each row's line starts in text_ (< 256 MiB)
  std::vector<std::uint32_t> lines_;      ///< the file's line number of each row (for messages)
};

/// text with every byte outside printable ASCII replaced by '?', at most max
/// characters (then "..."): for echoing user-supplied names in a message.
[[nodiscard]] std::string printable(std::string_view text, std::size_t max = 80);

}  // namespace ballwheel::sim

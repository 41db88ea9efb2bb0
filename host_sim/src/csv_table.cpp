#include "ballwheel/sim/csv_table.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

namespace ballwheel::sim {

namespace {

constexpr std::uintmax_t kMaxBytes = 256U * 1024U * 1024U;
constexpr std::size_t kMaxColumns = 1024;
constexpr std::size_t kMaxRows = 10000000;
constexpr std::size_t kMaxField = 1024;
constexpr std::size_t kMaxName = 64;

bool name_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '.' ||
         c == '-';
}

bool printable_char(char c) {
  const auto u = static_cast<unsigned char>(c);
  return u >= 0x20 && u < 0x7F;
}

[[noreturn]] void fail(const std::string& name, std::size_t line, const std::string& why) {
  throw CsvError(printable(name, 200) + ":" + std::to_string(line) + ": " + why);
}

/// Splits one line into fields (RFC 4180 quoting, no line breaks inside
/// quotes), checking every rule; `fields` keeps its capacity from line to line.
void split(std::string_view line, const std::string& name, std::size_t line_no, std::vector<std::string>& fields) {
  fields.clear();
  std::string field;
  bool quoted = false;
  bool was_quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (!printable_char(c)) {
      fail(name, line_no, "byte " + std::to_string(static_cast<unsigned>(static_cast<unsigned char>(c))) +
                              " at column " + std::to_string(i + 1) + " is not printable ASCII");
    }
    if (quoted) {
      if (c == '"') {
        if (i + 1 < line.size() && line[i + 1] == '"') {
          field.push_back('"');
          ++i;
        } else {
          quoted = false;
        }
      } else {
        field.push_back(c);
      }
    } else if (c == ',') {
      fields.push_back(std::move(field));
      field.clear();
      was_quoted = false;
    } else if (c == '"') {
      if (!field.empty() || was_quoted) fail(name, line_no, "a quote inside an unquoted field");
      quoted = true;
      was_quoted = true;
    } else {
      if (was_quoted) fail(name, line_no, "text after a quoted field");
      field.push_back(c);
    }
    if (field.size() > kMaxField) fail(name, line_no, "a field longer than " + std::to_string(kMaxField) + " characters");
  }
  if (quoted) fail(name, line_no, "a quoted field is not closed");
  fields.push_back(std::move(field));
}

/// Field `index` of a line split() accepted, unquoted, into out.
void field_at(std::string_view line, std::size_t index, std::string& out) {
  out.clear();
  std::size_t i = 0;
  for (std::size_t f = 0; f < index; ++f) {  // skip the fields before it
    bool quoted = false;
    for (; i < line.size(); ++i) {
      if (line[i] == '"') quoted = !quoted;  // "" inside quotes toggles twice
      if (line[i] == ',' && !quoted) break;
    }
    ++i;
  }
  bool quoted = false;
  for (; i < line.size(); ++i) {
    const char c = line[i];
    if (c == '"') {
      if (quoted && i + 1 < line.size() && line[i + 1] == '"') {
        out.push_back('"');
        ++i;
      } else {
        quoted = !quoted;
      }
    } else if (c == ',' && !quoted) {
      return;
    } else {
      out.push_back(c);
    }
  }
}

/// The line that starts at `begin` (without its \n and a \r before it).
std::string_view line_at(std::string_view text, std::size_t begin) {
  std::size_t end = text.find('\n', begin);
  if (end == std::string_view::npos) end = text.size();
  std::string_view line = text.substr(begin, end - begin);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  return line;
}

/// Whether a line holds data (not blank, not a comment).
bool data_line(std::string_view line) { return !line.empty() && line.front() != '#'; }

}  // namespace

std::string printable(std::string_view text, std::size_t max) {
  std::string out;
  for (const char c : text.substr(0, max)) out.push_back(printable_char(c) ? c : '?');
  if (text.size() > max) out += "...";
  return out;
}

CsvTable CsvTable::read(const std::string& path) {
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(st)) throw CsvError(printable(path, 200) + ": no such file");
  if (!std::filesystem::is_regular_file(st)) throw CsvError(printable(path, 200) + ": not a regular file");
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw CsvError(printable(path, 200) + ": cannot read its size (" + ec.message() + ")");
  if (size > kMaxBytes) {
    throw CsvError(printable(path, 200) + ": " + std::to_string(size) + " bytes, more than the " +
                   std::to_string(kMaxBytes) + " a log may have");
  }
  std::ifstream f(path, std::ios::binary);
  if (!f) throw CsvError(printable(path, 200) + ": cannot open it");
  std::string text(static_cast<std::size_t>(size), '\0');  // read once, kept as the table's storage
  f.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (f.bad() || static_cast<std::uintmax_t>(f.gcount()) != size) throw CsvError(printable(path, 200) + ": read error");
  return parse_owned(std::move(text), path);
}

CsvTable CsvTable::parse(std::string_view text, const std::string& name) { return parse_owned(std::string(text), name); }

CsvTable CsvTable::parse_owned(std::string&& owned, const std::string& name) {
  CsvTable t;
  t.name_ = name;
  if (owned.size() > kMaxBytes) {
    throw CsvError(printable(name, 200) + ": " + std::to_string(owned.size()) + " bytes, more than the " +
                   std::to_string(kMaxBytes) + " a log may have");
  }
  t.text_ = std::move(owned);
  const std::string_view text = t.text_;
  // The rows counted first, by their line ends alone: a file with too many is
  // refused before any of them is read.
  {
    std::size_t data = 0;
    std::size_t line_no = 0;
    for (std::size_t pos = 0; pos < text.size();) {
      const std::string_view line = line_at(text, pos);
      ++line_no;
      if (data_line(line) && ++data > kMaxRows + 1) {  // + the header
        fail(name, line_no, "more than " + std::to_string(kMaxRows) + " rows (refused before reading them)");
      }
      const std::size_t end = text.find('\n', pos);
      pos = end == std::string_view::npos ? text.size() : end + 1;
    }
  }
  std::size_t line_no = 0;
  std::size_t pos = 0;
  bool header = false;
  std::set<std::string> seen;
  std::vector<std::string> fields;
  while (pos < text.size()) {
    const std::size_t begin = pos;
    const std::string_view line = line_at(text, pos);
    const std::size_t end = text.find('\n', pos);
    pos = end == std::string_view::npos ? text.size() : end + 1;
    ++line_no;
    if (!data_line(line)) continue;  // blank lines, like comments, are skipped
    split(line, name, line_no, fields);
    if (!header) {
      if (fields.size() > kMaxColumns) fail(name, line_no, "more than " + std::to_string(kMaxColumns) + " columns");
      for (std::size_t i = 0; i < fields.size(); ++i) {
        const std::string& f = fields[i];
        if (f.empty()) fail(name, line_no, "column " + std::to_string(i + 1) + " of the header has no name");
        if (f.size() > kMaxName || !std::all_of(f.begin(), f.end(), name_char)) {
          fail(name, line_no, "column name '" + printable(f, 40) +
                                  "' is not letters, digits, '_', '.' or '-' (at most 64)");
        }
        if (!seen.insert(f).second) fail(name, line_no, "column '" + f + "' appears twice in the header");
      }
      t.header_ = std::move(fields);
      header = true;
      continue;
    }
    if (fields.size() != t.header_.size()) {
      fail(name, line_no, std::to_string(fields.size()) + " fields where the header has " +
                              std::to_string(t.header_.size()));
    }
    // Kept as where the line starts: its fields are read again when a column is asked for.
    t.row_begin_.push_back(static_cast<std::uint32_t>(begin));
    t.lines_.push_back(static_cast<std::uint32_t>(line_no));
  }
  if (!header) throw CsvError(printable(name, 200) + ": no header line (the file is empty or only comments)");
  return t;
}

int CsvTable::index(std::string_view column) const {
  for (std::size_t i = 0; i < header_.size(); ++i) {
    if (header_[i] == column) return static_cast<int>(i);
  }
  return -1;
}

std::string CsvTable::first_of(const std::vector<std::string>& candidates) const {
  for (const std::string& c : candidates) {
    if (has(c)) return c;
  }
  return "";
}

std::vector<double> CsvTable::number(std::string_view column) const {
  const int i = index(column);
  if (i < 0) {
    throw CsvError(printable(name_, 200) + ": no column '" + printable(column, 64) + "' (the header has " +
                   std::to_string(header_.size()) + " columns)");
  }
  std::vector<double> out;
  out.reserve(row_begin_.size());
  std::string f;
  for (std::size_t r = 0; r < row_begin_.size(); ++r) {
    field_at(line_at(text_, row_begin_[r]), static_cast<std::size_t>(i), f);
    double v = 0.0;
    const char* b = f.data();
    const char* e = f.data() + f.size();
    if (b != e && *b == '+') ++b;  // from_chars takes no leading '+'
    const auto [ptr, ec] = std::from_chars(b, e, v, std::chars_format::general);
    if (f.empty() || ec != std::errc() || ptr != e || !std::isfinite(v)) {
      fail(name_, lines_[r], "column '" + std::string(column) + "': '" + printable(f, 40) +
                                 "' is not a finite number");
    }
    out.push_back(v);
  }
  return out;
}

}  // namespace ballwheel::sim

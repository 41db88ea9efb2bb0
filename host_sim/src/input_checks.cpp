#include "ballwheel/sim/input_checks.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>
#include <vector>

namespace ballwheel::sim {

namespace {

std::string num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

/// errno in the words the messages use (lower case, as the rest of the line).
std::string errno_words(int e) {
  switch (e) {
    case ENOENT: return "no such file";
    case EACCES:
    case EPERM: return "permission denied";
    case EISDIR: return "it is a directory";
    case ENOTDIR: return "a part of the path is not a directory";
    case ELOOP: return "too many symbolic links";
    case ENAMETOOLONG: return "the name is too long";
    default: return std::strerror(e);
  }
}

}  // namespace

std::string printable_line(std::string_view text, std::size_t max_chars) {
  static constexpr std::array<char, 16> kHex{'0', '1', '2', '3', '4', '5', '6', '7',
                                             '8', '9', 'a', 'b', 'c', 'd', 'e', 'f'};
  std::string out;
  out.reserve(std::min(text.size(), max_chars) + 16);
  std::size_t i = 0;
  for (; i < text.size() && out.size() < max_chars; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7F) {
      out.push_back(static_cast<char>(c));
    } else {
      out += "\\x";
      out.push_back(kHex[c >> 4U]);
      out.push_back(kHex[c & 0xFU]);
    }
  }
  if (i < text.size()) out += "... (" + std::to_string(text.size()) + " bytes)";
  return out;
}

std::string quote_input(std::string_view raw, std::size_t max_chars) {
  return "'" + printable_line(raw, max_chars) + "'";
}

ScenarioError::ScenarioError(const std::string& key, const std::string& reason)
    : std::runtime_error(printable_line(printable_line(key, 200) + ": " + reason)),
      key_(printable_line(key, 200)) {}

void check_range(const std::string& key, double v, double min, double max, std::string_view unit,
                 std::string_view why) {
  if (std::isfinite(v) && v >= min && v <= max) return;
  const std::string u = unit.empty() || unit == "-" ? std::string() : " " + std::string(unit);
  throw ScenarioError(key, "must be in " + num(min) + ".." + num(max) + u +
                               (why.empty() ? std::string() : ", " + std::string(why)) + " (got " + num(v) + u +
                               ")");
}

std::uint64_t parse_integer_option(std::string_view text, const std::string& option, std::uint64_t min,
                                   std::uint64_t max) {
  const std::string range = " in " + std::to_string(min) + ".." + std::to_string(max);
  const auto bad = [&] { return ScenarioError(option, "must be an integer" + range + " (got " + quote_input(text) + ")"); };
  if (text.empty() || text.size() > 20) throw bad();
  std::uint64_t v = 0;
  for (const char ch : text) {
    if (ch < '0' || ch > '9') throw bad();
    const auto d = static_cast<std::uint64_t>(ch - '0');
    if (v > (UINT64_MAX - d) / 10U) throw bad();  // would wrap
    v = v * 10U + d;
  }
  if (v < min || v > max) throw bad();
  return v;
}

std::string read_input_file(const std::string& path, std::size_t max_bytes, std::string_view what) {
  const std::string cannot = "cannot read the " + std::string(what) + ": ";
  // O_NONBLOCK: a FIFO without a writer must not hang the open; regular files ignore it.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) throw ScenarioError(path, cannot + errno_words(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw ScenarioError(path, cannot + errno_words(errno));
  if (S_ISDIR(st.st_mode)) throw ScenarioError(path, cannot + "it is a directory");
  if (!S_ISREG(st.st_mode)) throw ScenarioError(path, cannot + "it is not a regular file");
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
    throw ScenarioError(path, "the " + std::string(what) + " is " + std::to_string(st.st_size) +
                                  " bytes; at most " + std::to_string(max_bytes) + " are read");
  }
  // Read to the end (a file may grow), but never more than max_bytes + 1, in
  // a buffer of the file's size rather than of the limit.
  std::string text;
  std::size_t got = 0;
  while (true) {
    if (got == text.size()) {
      if (text.size() > max_bytes) break;
      text.resize(std::min(max_bytes + 1, std::max<std::size_t>(static_cast<std::size_t>(st.st_size) + 1,
                                                                  2 * text.size() + 4096)));
    }
    const ssize_t n = ::read(fd, text.data() + got, text.size() - got);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw ScenarioError(path, cannot + errno_words(errno));
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  if (got > max_bytes) {
    throw ScenarioError(path, "the " + std::string(what) + " is longer than " + std::to_string(max_bytes) +
                                  " bytes (it grew while being read)");
  }
  text.resize(got);
  return text;
}

std::size_t toml_nesting_depth(std::string_view text, std::size_t* line_out, std::size_t limit) {
  // A small scanner of TOML's structure, not a parser: strings and comments
  // are skipped; a header's dots, a key's dots, '[' and '{' in values count.
  enum class Frame { kArray, kInline };
  struct Open {
    Frame kind;
    std::size_t depth;
  };
  std::vector<Open> stack;
  std::size_t header_depth = 0;  // of the current [table]
  std::size_t deepest = 0;
  std::size_t line = 1;
  std::size_t deepest_line = 1;
  bool line_start = true;        // top level, before a key or a header
  bool in_key = false;           // counting a key's dots
  bool in_header = false;        // inside [ ... ] of a header line
  std::size_t key_base = 0;      // depth the key's first part adds to
  std::size_t dots = 0;
  std::size_t cur = 0;           // depth a container opened here would add to
  std::size_t first_over_line = 0;  // where the depth first exceeds `limit`
  const auto note = [&](std::size_t d) {
    if (d > deepest) {
      deepest = d;
      deepest_line = line;
    }
    if (d > limit && first_over_line == 0) first_over_line = line;
  };
  const std::size_t n = text.size();
  std::size_t i = 0;
  // Skips a string starting at i (a quote); leaves i after it. Newlines inside
  // multi-line strings are counted; a single-line string ends at a newline.
  const auto skip_string = [&] {
    const char q = text[i];
    const bool multi = i + 2 < n && text[i + 1] == q && text[i + 2] == q;
    i += multi ? 3 : 1;
    while (i < n) {
      const char c = text[i];
      if (c == '\\' && q == '"') {
        i += 2;
        continue;
      }
      if (c == '\n') {
        ++line;
        if (!multi) return;  // malformed; toml++ stops here
      }
      if (c == q && (!multi || (i + 2 < n && text[i + 1] == q && text[i + 2] == q))) {
        i += multi ? 3 : 1;
        return;
      }
      ++i;
    }
  };
  bool array_header = false;
  while (i < n) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      ++i;
      if (stack.empty()) {
        line_start = true;
        in_key = false;
        in_header = false;
        cur = 0;
      }
      continue;
    }
    if (c == ' ' || c == '\t' || c == '\r') {
      ++i;
      continue;
    }
    if (c == '#') {
      while (i < n && text[i] != '\n') ++i;
      continue;
    }
    if (line_start) {
      line_start = false;
      if (c == '[') {
        in_header = true;
        dots = 0;
        ++i;
        array_header = i < n && text[i] == '[';
        if (array_header) ++i;
        continue;
      }
      in_key = true;
      key_base = header_depth;
      dots = 0;
    }
    if (c == '"' || c == '\'') {
      skip_string();
      continue;
    }
    if (in_header) {
      if (c == '.') ++dots;
      if (c == ']') {
        header_depth = dots + (array_header ? 2 : 1);  // an array of tables is one more
        note(header_depth);
        in_header = false;
        cur = 0;
        while (i < n && text[i] != '\n' && text[i] != '#') ++i;  // the rest of the line
        continue;
      }
      ++i;
      continue;
    }
    if (in_key) {
      if (c == '.') ++dots;
      if (c == '=') {
        in_key = false;
        cur = key_base + dots + 1;
        note(cur);
      }
      ++i;
      continue;
    }
    // A value.
    if (c == '[' || c == '{') {
      const std::size_t d = cur + 1;
      note(d);
      stack.push_back({c == '[' ? Frame::kArray : Frame::kInline, d});
      cur = d;
      if (c == '{') {
        in_key = true;
        key_base = d;
        dots = 0;
      }
    } else if (c == ']' || c == '}') {
      if (!stack.empty()) stack.pop_back();
      cur = stack.empty() ? cur : stack.back().depth;
    } else if (c == ',' && !stack.empty()) {
      cur = stack.back().depth;
      if (stack.back().kind == Frame::kInline) {
        in_key = true;
        key_base = cur;
        dots = 0;
      }
    }
    ++i;
  }
  if (line_out != nullptr) *line_out = first_over_line != 0 ? first_over_line : deepest_line;
  return deepest;
}

void check_toml_nesting(std::string_view text, const std::string& where) {
  std::size_t line = 0;
  const std::size_t depth = toml_nesting_depth(text, &line, kMaxTomlNesting);
  if (depth > kMaxTomlNesting) {
    throw ScenarioError(where + ":" + std::to_string(line),
                        "tables, keys and arrays nest " + std::to_string(depth) + " deep here; a scenario needs " +
                            "at most " + std::to_string(kMaxTomlNesting) +
                            " (e.g. controller.model.ball_mass_kg is 3): not parsed");
  }
}

}  // namespace ballwheel::sim

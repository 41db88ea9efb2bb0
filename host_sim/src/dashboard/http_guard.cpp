#include "http_guard.hpp"

#include <array>
#include <cstdint>
#include <random>

namespace ballwheel::sim::dashboard {

namespace {

/// Equal strings, in time that depends on the lengths only.
bool same(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff = static_cast<unsigned char>(diff | (a[i] ^ b[i]));
  return diff == 0;
}

}  // namespace

HttpGuard::HttpGuard(std::string token, std::vector<std::string> hosts) : token_(std::move(token)), hosts_(std::move(hosts)) {}

std::string HttpGuard::check(std::string_view method, std::string_view target, std::string_view host,
                             std::optional<std::string_view> origin) const {
  if (method != "GET") return "only GET is served here";
  const std::optional<std::string> t = query_value(target, "token");
  if (!t || !same(*t, token_)) return "no valid token: open the URL the dashboard printed";
  bool host_ok = false;
  for (const std::string& h : hosts_) host_ok = host_ok || h == host;
  if (!host_ok) return "foreign Host header (the dashboard answers only under its own address)";
  if (origin) {
    bool origin_ok = false;
    for (const std::string& h : hosts_) origin_ok = origin_ok || *origin == "http://" + h;
    if (!origin_ok) return "foreign Origin (a page from elsewhere may not use the dashboard)";
  }
  return {};
}

std::vector<std::string> host_names(const std::string& host, unsigned port) {
  const std::string p = ":" + std::to_string(port);
  std::vector<std::string> names;
  const bool loopback = host == "127.0.0.1" || host == "localhost" || host == "::1" || host == "0.0.0.0" || host == "::";
  if (loopback) names = {"127.0.0.1" + p, "localhost" + p, "[::1]" + p};
  const std::string given = (host.find(':') != std::string::npos ? "[" + host + "]" : host) + p;
  bool have = false;
  for (const std::string& n : names) have = have || n == given;
  if (!have && host != "0.0.0.0" && host != "::") names.push_back(given);
  return names;
}

std::string random_token() {
  std::random_device rd;  // /dev/urandom on Linux
  static constexpr std::array<char, 16> kHex{'0', '1', '2', '3', '4', '5', '6', '7',
                                              '8', '9', 'a', 'b', 'c', 'd', 'e', 'f'};
  std::string t;
  for (int i = 0; i < 4; ++i) {
    std::uint32_t v = rd();
    for (int j = 0; j < 8; ++j) {
      t.push_back(kHex[v & 0xFU]);
      v >>= 4U;
    }
  }
  return t;
}

std::optional<std::string> query_value(std::string_view target, std::string_view key) {
  const std::size_t q = target.find('?');
  if (q == std::string_view::npos) return std::nullopt;
  std::string_view rest = target.substr(q + 1);
  while (!rest.empty()) {
    const std::size_t amp = rest.find('&');
    const std::string_view pair = rest.substr(0, amp);
    const std::size_t eq = pair.find('=');
    if (pair.substr(0, eq) == key) return std::string(eq == std::string_view::npos ? std::string_view{} : pair.substr(eq + 1));
    if (amp == std::string_view::npos) break;
    rest = rest.substr(amp + 1);
  }
  return std::nullopt;
}

std::string_view target_path(std::string_view target) { return target.substr(0, target.find('?')); }

}  // namespace ballwheel::sim::dashboard

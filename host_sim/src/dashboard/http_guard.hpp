#pragma once
// Who may talk to the dashboard (docs/dashboard.md, "Safety"): a page that can
// arm a motor answers only requests that carry its random token and come
// from its own origin. Checked on every HTTP request and on the WebSocket's
// upgrade, before anything else is read or done:
//
//   method   GET only (the page changes the board through its WebSocket)
//   token    ?token=T in the target, compared in constant time
//   Host     one of the names the server listens under (127.0.0.1:PORT,
//            localhost:PORT, [::1]:PORT, or the --http HOST:PORT given): a
//            DNS-rebinding page reaches us under its own name and is refused
//   Origin   absent (a typed URL, a top-level navigation) or http://HOST for one
//            of those Hosts: a foreign page's fetch or WebSocket is refused
//
// Host only; pure functions, no I/O.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace ballwheel::sim::dashboard {

class HttpGuard {
 public:
  /// hosts: the Host header values this server answers to ("127.0.0.1:8080", ...).
  HttpGuard(std::string token, std::vector<std::string> hosts);

  /// Empty when the request may be served; else why not (the 403's body).
  [[nodiscard]] std::string check(std::string_view method, std::string_view target, std::string_view host,
                                  std::optional<std::string_view> origin) const;

  [[nodiscard]] const std::string& token() const { return token_; }
  [[nodiscard]] const std::vector<std::string>& hosts() const { return hosts_; }

 private:
  std::string token_;
  std::vector<std::string> hosts_;
};

/// The Host values a server bound to host:port answers to: the loopback names
/// for a loopback or wildcard address, and host:port as given.
[[nodiscard]] std::vector<std::string> host_names(const std::string& host, unsigned port);

/// 32 hex digits from the OS's random source (std::random_device: /dev/urandom).
[[nodiscard]] std::string random_token();

/// The value of `key` in a request target's query ("/x?a=1&token=T" -> "T"), percent-decoding none.
[[nodiscard]] std::optional<std::string> query_value(std::string_view target, std::string_view key);
/// The target's path (before '?').
[[nodiscard]] std::string_view target_path(std::string_view target);

}  // namespace ballwheel::sim::dashboard

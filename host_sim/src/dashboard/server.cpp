// The dashboard's HTTP and WebSocket server (dashboard.hpp) on Boost.Beast:
// one io_context thread for every connection, the link on its own thread
// (bridge.hpp). Pages are served the same messages, in the same order: the
// snapshot when they connect, then every broadcast. A page that cannot keep
// up loses telemetry batches (counted and told), never answers or state.
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <deque>
#include <filesystem>
#include <functional>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "bridge.hpp"
#include "dashboard.hpp"
#include "http_guard.hpp"

namespace ballwheel::sim::dashboard {

namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
namespace fs = std::filesystem;
using tcp = net::ip::tcp;
using json = nlohmann::json;

constexpr std::size_t kMaxQueuedBatches = 25;  ///< 0.5 s of telemetry waiting for a slow page

std::optional<std::string> read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  if (!f) return std::nullopt;
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

const char* content_type(const fs::path& p) {
  const std::string e = p.extension().string();
  if (e == ".html") return "text/html; charset=utf-8";
  if (e == ".js") return "text/javascript; charset=utf-8";
  if (e == ".css") return "text/css; charset=utf-8";
  if (e == ".json") return "application/json";
  if (e == ".csv") return "text/csv; charset=utf-8";
  if (e == ".png") return "image/png";
  if (e == ".svg") return "image/svg+xml";
  return "text/plain; charset=utf-8";
}

/// Whether `p` (resolved) lies inside `root` (resolved).
bool inside(const fs::path& root, const fs::path& p) {
  const auto r = root.lexically_normal().string();
  const auto q = p.lexically_normal().string();
  return q.size() > r.size() && q.compare(0, r.size(), r) == 0 && q[r.size()] == '/';
}

class Server;

class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(tcp::socket&& s, Server& server) : ws_(std::move(s)), server_(server) {}
  void start(http::request<http::string_body> req);
  /// On the server's thread.
  void send(const std::shared_ptr<const std::string>& m, bool droppable) {
    if (closed_) return;
    if (droppable && queue_.size() >= kMaxQueuedBatches) {
      ++dropped_;
      return;
    }
    queue_.push_back(m);
    if (queue_.size() == 1) write();
  }
  [[nodiscard]] std::uint64_t dropped() const { return dropped_; }

 private:
  void read();
  void write() {
    ws_.text(true);
    ws_.async_write(net::buffer(*queue_.front()), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return self->close();
      self->queue_.pop_front();
      if (!self->queue_.empty()) self->write();
    });
  }
  void close();

  websocket::stream<beast::tcp_stream> ws_;
  Server& server_;
  beast::flat_buffer buffer_;
  std::deque<std::shared_ptr<const std::string>> queue_;
  std::uint64_t dropped_ = 0;
  bool closed_ = false;
};

class Server {
 public:
  Server(const DashboardOptions& o, std::ostream& out)
      : o_(o), out_(out), acceptor_(ioc_), guard_("", {}),
        bridge_(BridgeOptions{o.port, o.baud, o.timeout, fs::absolute(o.results_dir).lexically_normal().string()},
                [this](std::string m, bool droppable) { broadcast(std::move(m), droppable); }, out) {
    if (!fs::is_regular_file(fs::path(o.web_dir) / "index.html")) {
      throw std::runtime_error("dashboard: the page is missing (" + o.web_dir + "/index.html)");
    }
    if (!fs::is_regular_file(fs::path(o.uplot_dir) / "uPlot.iife.min.js")) {
      throw std::runtime_error("dashboard: uPlot is missing (" + o.uplot_dir +
                               "/uPlot.iife.min.js): run cmake/setup-debian.sh (npm ci in host_sim/web)");
    }
    const std::size_t colon = o.http.rfind(':');
    if (colon == std::string::npos || colon == 0) throw std::invalid_argument("--http " + o.http + ": expected HOST:PORT");
    std::string host = o.http.substr(0, colon);
    if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
    const std::string port = o.http.substr(colon + 1);
    tcp::resolver resolver(ioc_);
    beast::error_code ec;
    const auto found = resolver.resolve(host, port, tcp::resolver::numeric_service, ec);
    if (ec || found.empty()) throw std::invalid_argument("--http " + o.http + ": cannot resolve the host");
    const tcp::endpoint ep = found.begin()->endpoint();
    acceptor_.open(ep.protocol());
    acceptor_.set_option(net::socket_base::reuse_address(true));
    acceptor_.bind(ep, ec);
    if (ec) throw std::runtime_error("dashboard: cannot listen on " + o.http + ": " + ec.message());
    acceptor_.listen();
    const unsigned bound = acceptor_.local_endpoint().port();
    guard_ = HttpGuard(o.token.empty() ? random_token() : o.token, host_names(host, bound));
    url_ = "http://" + guard_.hosts().front() + "/?token=" + guard_.token();
    if (!ep.address().is_loopback()) {
      out_ << "dashboard: warning: listening on " << ep.address().to_string()
           << ", not only this machine: anyone with the URL can arm the motor\n";
    }
  }

  void run(const std::atomic<bool>& stop) {
    accept();
    std::thread link([&] { bridge_.run(stop); });
    net::steady_timer poll(ioc_);
    std::function<void()> watch = [&] {
      poll.expires_after(std::chrono::milliseconds(100));
      poll.async_wait([&](beast::error_code) {
        if (stop.load()) {
          ioc_.stop();
          return;
        }
        watch();
      });
    };
    watch();
    out_ << "dashboard: open " << url_ << "\n" << std::flush;
    ioc_.run();
    link.join();
  }

  // ---- on the server's thread ----
  const HttpGuard& guard() const { return guard_; }
  void join(const std::shared_ptr<WsSession>& s) {
    pages_.insert(s);
    for (const std::string& m : bridge_.snapshot()) s->send(std::make_shared<const std::string>(m), false);
    bridge_.pages(pages_.size());
  }
  void leave(const std::shared_ptr<WsSession>& s) {
    if (pages_.erase(s) > 0) bridge_.pages(pages_.size());
  }
  void from_page(std::string text, const std::weak_ptr<WsSession>& from) {
    bridge_.submit(text, [this, from](std::string reply) {
      net::post(ioc_, [from, m = std::make_shared<const std::string>(std::move(reply))] {
        if (const auto s = from.lock()) s->send(m, false);
      });
    });
  }

  http::response<http::string_body> serve(const http::request<http::string_body>& req) const {
    const std::string path(target_path(std::string_view(req.target().data(), req.target().size())));
    const auto reply = [&](http::status st, std::string body, const char* type) {
      http::response<http::string_body> res{st, req.version()};
      res.set(http::field::content_type, type);
      res.set(http::field::cache_control, "no-store");
      res.set("Referrer-Policy", "no-referrer");
      res.set("X-Content-Type-Options", "nosniff");
      res.set("Content-Security-Policy",
              "default-src 'self'; img-src 'self' data:; connect-src 'self' ws://" + guard_.hosts().front() +
                  "; frame-ancestors 'none'; form-action 'none'");
      res.keep_alive(req.keep_alive());
      res.body() = std::move(body);
      res.prepare_payload();
      return res;
    };
    const auto not_found = [&] { return reply(http::status::not_found, "not found\n", "text/plain"); };
    static const std::regex kWebFile("/([a-z_-]+\\.(html|js|css|svg))");
    static const std::regex kUplotFile("/uplot/(uPlot\\.(iife\\.min\\.js|min\\.css))");
    static const std::regex kResultFile("/files/([A-Za-z0-9][A-Za-z0-9_.-]{0,63})/([A-Za-z0-9_-]+\\.(csv|json|png))");
    std::smatch m;
    if (path == "/" || path == "/index.html") {
      std::optional<std::string> page = read_file(fs::path(o_.web_dir) / "index.html");
      if (!page) return not_found();
      for (std::size_t at = page->find("__TOKEN__"); at != std::string::npos; at = page->find("__TOKEN__", at)) {
        page->replace(at, 9, guard_.token());
      }
      return reply(http::status::ok, std::move(*page), "text/html; charset=utf-8");
    }
    if (std::regex_match(path, m, kWebFile)) {
      const fs::path p = fs::path(o_.web_dir) / m[1].str();
      std::optional<std::string> body = read_file(p);
      return body ? reply(http::status::ok, std::move(*body), content_type(p)) : not_found();
    }
    if (std::regex_match(path, m, kUplotFile)) {
      const fs::path p = fs::path(o_.uplot_dir) / m[1].str();
      std::optional<std::string> body = read_file(p);
      return body ? reply(http::status::ok, std::move(*body), content_type(p)) : not_found();
    }
    if (path == "/api/results") return reply(http::status::ok, results().dump(), "application/json");
    if (std::regex_match(path, m, kResultFile)) {
      std::error_code ec;
      const fs::path root = fs::weakly_canonical(fs::absolute(o_.results_dir), ec);
      const fs::path p = fs::weakly_canonical(root / m[1].str() / m[2].str(), ec);
      if (ec || !inside(root, p) || !fs::is_regular_file(p)) return not_found();
      std::optional<std::string> body = read_file(p);
      return body ? reply(http::status::ok, std::move(*body), content_type(p)) : not_found();
    }
    return not_found();
  }

 private:
  void accept() {
    acceptor_.async_accept(ioc_, [this](beast::error_code ec, tcp::socket s) {
      if (!ec) start_http(std::move(s));
      accept();
    });
  }
  void start_http(tcp::socket s);

  void broadcast(std::string m, bool droppable) {
    net::post(ioc_, [this, droppable, p = std::make_shared<const std::string>(std::move(m))] {
      for (const auto& s : pages_) s->send(p, droppable);
    });
  }

  /// The result directories under --results: a recording (link.json) or a simulation.
  json results() const {
    json list = json::array();
    std::error_code ec;
    const fs::path root = fs::absolute(o_.results_dir);
    for (const fs::directory_entry& e : fs::directory_iterator(root, ec)) {
      const std::string name = e.path().filename().string();
      static const std::regex kName("[A-Za-z0-9][A-Za-z0-9_.-]{0,63}");
      if (!e.is_directory(ec) || !std::regex_match(name, kName) || !fs::is_regular_file(e.path() / "trajectory.csv", ec)) continue;
      const auto t = fs::last_write_time(e.path() / "trajectory.csv", ec);
      list.push_back({{"name", name},
                      {"kind", fs::is_regular_file(e.path() / "link.json", ec) ? "recording" : "simulation"},
                      {"age_s", std::chrono::duration<double>(fs::file_time_type::clock::now() - t).count()}});
    }
    return list;
  }

  const DashboardOptions& o_;
  std::ostream& out_;
  net::io_context ioc_;
  tcp::acceptor acceptor_;
  HttpGuard guard_;
  std::string url_;
  std::set<std::shared_ptr<WsSession>> pages_;
  Bridge bridge_;
};

void WsSession::start(http::request<http::string_body> req) {
  ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  ws_.read_message_max(64 * 1024);
  ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
    if (ec) return;
    self->server_.join(self);
    self->read();
  });
}

void WsSession::read() {
  ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
    if (ec) return self->close();
    std::string text = beast::buffers_to_string(self->buffer_.data());
    self->buffer_.consume(self->buffer_.size());
    self->server_.from_page(std::move(text), self);
    self->read();
  });
}

void WsSession::close() {
  if (closed_) return;
  closed_ = true;
  queue_.clear();
  server_.leave(shared_from_this());
}

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket&& s, Server& server) : stream_(std::move(s)), server_(server) {}
  void read() {
    req_ = {};
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(stream_, buffer_, req_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return self->shut();
      self->handle();
    });
  }

 private:
  void handle() {
    const auto field = [&](http::field f) -> std::optional<std::string_view> {
      const auto it = req_.find(f);
      if (it == req_.end()) return std::nullopt;
      return std::string_view(it->value().data(), it->value().size());
    };
    const std::string refusal =
        server_.guard().check(std::string_view(req_.method_string().data(), req_.method_string().size()),
                              std::string_view(req_.target().data(), req_.target().size()),
                              field(http::field::host).value_or(""), field(http::field::origin));
    if (!refusal.empty()) {
      auto res = std::make_shared<http::response<http::string_body>>(http::status::forbidden, req_.version());
      res->set(http::field::content_type, "text/plain; charset=utf-8");
      res->keep_alive(false);
      res->body() = "refused: " + refusal + "\n";
      res->prepare_payload();
      return write(res);
    }
    if (websocket::is_upgrade(req_)) {
      if (target_path(std::string_view(req_.target().data(), req_.target().size())) != "/ws") return shut();
      stream_.expires_never();
      std::make_shared<WsSession>(stream_.release_socket(), server_)->start(std::move(req_));
      return;
    }
    write(std::make_shared<http::response<http::string_body>>(server_.serve(req_)));
  }
  void write(const std::shared_ptr<http::response<http::string_body>>& res) {
    http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
      if (ec || !res->keep_alive()) return self->shut();
      self->read();
    });
  }
  void shut() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  }

  beast::tcp_stream stream_;
  Server& server_;
  beast::flat_buffer buffer_;
  http::request<http::string_body> req_;
};

void Server::start_http(tcp::socket s) { std::make_shared<HttpSession>(std::move(s), *this)->read(); }

}  // namespace

void run_dashboard(const DashboardOptions& o, std::ostream& out, const std::atomic<bool>& stop) {
  Server server(o, out);
  server.run(stop);
}

}  // namespace ballwheel::sim::dashboard

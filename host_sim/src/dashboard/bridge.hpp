#pragma once
// The dashboard's link thread (docs/dashboard.md): the one LinkClient to the
// board (link_client.hpp, over link_transport.hpp's serial port or TCP),
// shared by every page. It keeps the board's telemetry on at 1 kHz and hands
// it to the pages in batches (every 20 ms), with the host's receive time of
// each tick; it serves the pages' requests one at a time, in order, and tells
// every page what changed (the parameters, a command's outcome), so that two
// pages show the same board. A recording collects the same telemetry into
// link_record.hpp's Recording and writes it as `ballwheel-link record` does.
//
// When the link fails it says so to every page and connects again every
// second. The board's rule on a lost link applies unchanged: the loop does
// not depend on the link, so an armed board keeps balancing (docs/link.md).
//
// Messages are JSON text (docs/dashboard.md lists them). Host only.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <iosfwd>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace ballwheel::sim::dashboard {

struct BridgeOptions {
  std::string port;  ///< ballwheel-link's --port
  std::uint32_t baud = 921600;
  std::chrono::milliseconds timeout{2000};
  std::string results_dir;  ///< where recordings go (absolute)
};

class Bridge {
 public:
  /// To every page (called from the link thread; must not block).
  using Broadcast = std::function<void(std::string message, bool droppable)>;
  /// To the page that asked.
  using Reply = std::function<void(std::string message)>;

  Bridge(BridgeOptions o, Broadcast broadcast, std::ostream& log);
  ~Bridge();
  Bridge(const Bridge&) = delete;
  Bridge& operator=(const Bridge&) = delete;

  /// The link thread's body: until stop.
  void run(const std::atomic<bool>& stop);

  /// A page's request (any thread): queued, answered through reply.
  void submit(const std::string& text, Reply reply);
  /// What a new page needs first: the board, its parameters, the link's state.
  [[nodiscard]] std::vector<std::string> snapshot() const;
  /// The number of pages connected changed (any thread).
  void pages(std::size_t n);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ballwheel::sim::dashboard

// Result directories: the contract is in result_directory.hpp and
// docs/simulator.md. Everything that changes the file system goes through a
// directory descriptor of --out's parent, opened once: the directory checked
// is the directory replaced.
#include "ballwheel/sim/result_directory.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <climits>
#include <cerrno>
#include <charconv>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <ostream>
#include <sstream>

#include "ballwheel/sim/input_checks.hpp"

extern char** environ;

namespace ballwheel::sim {

namespace fs = std::filesystem;

OutputDirError::OutputDirError(const std::string& message) : std::runtime_error(printable_line(message)) {}

PlotError::PlotError(const std::string& message, std::string png)
    : std::runtime_error(printable_line(message)), png_(std::move(png)) {}

const ResultKind& run_result_kind() {
  static const ResultKind kind{"ballwheel-sim",
                               "summary.json",
                               {"trajectory.csv", "summary.json", "plot.gp", "theta1.png", "theta2.png",
                                "voltage.png", "normal_force.png"}};
  return kind;
}

const ResultKind& sweep_result_kind() {
  static const ResultKind kind{"sweep", "sweep.json", {"sweep.csv", "sweep.json", "sweep.gp", "sweep.png"}};
  return kind;
}

const ResultKind& montecarlo_result_kind() {
  static const ResultKind kind{
      "montecarlo",
      "montecarlo.json",
      {"montecarlo.csv", "montecarlo.json", "histogram.csv", "histogram.gp", "settling_time.png"}};
  return kind;
}

namespace {

/// In every staging directory from its creation until just before the swap:
/// proof that a stale .NAME.tmp-XXXXXX is ours.
constexpr const char* kStagingMarker = ".ballwheel-sim-staging";
/// gnuplot's stdout and stderr while it runs (removed before the swap).
constexpr const char* kPlotLog = ".gnuplot.log";

std::string errno_text(int e) { return std::strerror(e); }

class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  Fd(Fd&& o) noexcept : fd_(o.release()) {}
  Fd& operator=(Fd&& o) noexcept {
    if (this != &o) reset(o.release());
    return *this;
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() { reset(); }
  [[nodiscard]] int get() const { return fd_; }
  [[nodiscard]] bool ok() const { return fd_ >= 0; }
  int release() {
    const int f = fd_;
    fd_ = -1;
    return f;
  }
  void reset(int f = -1) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = f;
  }

 private:
  int fd_ = -1;
};

constexpr int kDirFlags = O_RDONLY | O_DIRECTORY | O_CLOEXEC;

struct Identity {
  dev_t dev = 0;
  ino_t ino = 0;
  bool operator==(const Identity&) const = default;
};

Identity identity(const struct stat& st) { return {st.st_dev, st.st_ino}; }

/// Whether dir_fd's entry `name` (a directory, not followed) is the root of a
/// mount: another device than its parent, or statx's mount-root attribute
/// (a bind mount of the same file system).
bool is_mount_point(int parent_fd, const char* name, const struct stat& st, const struct stat& parent_st) {
  if (st.st_dev != parent_st.st_dev) return true;
  struct statx sx {};
  if (::statx(parent_fd, name, AT_SYMLINK_NOFOLLOW, STATX_BASIC_STATS, &sx) == 0 &&
      (sx.stx_attributes_mask & STATX_ATTR_MOUNT_ROOT) != 0U) {
    return (sx.stx_attributes & STATX_ATTR_MOUNT_ROOT) != 0U;
  }
  return false;
}

/// The names in a directory (not . and ..). Returns false on a read error.
bool list_directory(int dir_fd, std::vector<std::string>& names) {
  const int dup = ::openat(dir_fd, ".", kDirFlags);
  if (dup < 0) return false;
  DIR* d = ::fdopendir(dup);
  if (d == nullptr) {
    ::close(dup);
    return false;
  }
  errno = 0;
  while (const dirent* e = ::readdir(d)) {
    const std::string n = e->d_name;
    if (n != "." && n != "..") names.push_back(n);
    errno = 0;
  }
  const bool ok = errno == 0;
  ::closedir(d);
  return ok;
}

bool known_file(const ResultKind& kind, const std::string& name) {
  return std::find(kind.files.begin(), kind.files.end(), name) != kind.files.end();
}

/// Removes from dir_fd the entries named like the kind's files (and our
/// staging files), by name, regular files only; then the directory itself
/// (parent_fd/name) if it is empty. Returns whether the directory is gone.
bool remove_our_files(int parent_fd, const std::string& name, const ResultKind& kind) {
  const int fd = ::openat(parent_fd, name.c_str(), kDirFlags | O_NOFOLLOW);
  if (fd < 0) return errno == ENOENT;
  std::vector<std::string> names;
  const bool listed = list_directory(fd, names);
  for (const std::string& n : names) {
    if (!known_file(kind, n) && n != kStagingMarker && n != kPlotLog) continue;
    struct stat st {};
    if (::fstatat(fd, n.c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0 && S_ISREG(st.st_mode)) {
      ::unlinkat(fd, n.c_str(), 0);
    }
  }
  ::close(fd);
  return listed && ::unlinkat(parent_fd, name.c_str(), AT_REMOVEDIR) == 0;
}

// ---------------------------------------------------------------------------
// Clean-up on SIGINT, SIGTERM, SIGHUP: one slot, read by the handler with
// async-signal-safe calls only (openat, unlinkat, kill, waitpid, close).

constexpr std::size_t kMaxCleanupFiles = 16;
constexpr std::size_t kMaxName = 256;

struct CleanupSlot {
  std::atomic<bool> active{false};
  int parent_fd = -1;
  std::array<char, kMaxName> staging{};
  std::array<char, kMaxName> lock{};
  std::array<std::array<char, kMaxName>, kMaxCleanupFiles> files{};
  std::size_t file_count = 0;
  std::atomic<pid_t> child{0};
};

CleanupSlot g_cleanup;  // NOLINT(cppcoreguidelines-avoid-non-const-global-variables): the signal handler's slot

/// TemporaryFiles' slot: absolute paths of files and of the directory that
/// holds them, removed by the handler too.
struct TemporarySlot {
  std::atomic<bool> active{false};
  std::array<std::array<char, PATH_MAX>, TemporaryFiles::kMaxFiles> files{};
  std::size_t file_count = 0;
  std::array<char, PATH_MAX> dir{};
};
TemporarySlot g_temporary;  // NOLINT(cppcoreguidelines-avoid-non-const-global-variables): the signal handler's slot

/// SignalDeferral's state: how many exist, and the first signal that came.
std::atomic<int> g_deferrals{0};      // NOLINT(cppcoreguidelines-avoid-non-const-global-variables)
volatile std::sig_atomic_t g_pending = 0;  // NOLINT(cppcoreguidelines-avoid-non-const-global-variables)

extern "C" void cleanup_and_die(int sig) {
  const int saved = errno;
  if (g_deferrals.load() > 0 && g_pending == 0) {
    g_pending = sig;  // the program ends what it is doing and unwinds; a second signal does not wait
    errno = saved;
    return;
  }
  if (g_temporary.active.load()) {
    for (std::size_t i = 0; i < g_temporary.file_count; ++i) ::unlink(g_temporary.files[i].data());
    if (g_temporary.dir[0] != '\0') ::rmdir(g_temporary.dir.data());
  }
  if (g_cleanup.active.load()) {
    const pid_t child = g_cleanup.child.load();
    if (child > 0) {
      ::kill(child, SIGKILL);
      ::waitpid(child, nullptr, 0);
    }
    // Whatever is under the staging name now: before the swap our new
    // result, after it the previous one being removed anyway.
    const int fd = g_cleanup.staging[0] == '\0'
                       ? -1
                       : ::openat(g_cleanup.parent_fd, g_cleanup.staging.data(), kDirFlags | O_NOFOLLOW);
    if (fd >= 0) {
      for (std::size_t i = 0; i < g_cleanup.file_count; ++i) ::unlinkat(fd, g_cleanup.files[i].data(), 0);
      ::close(fd);
      ::unlinkat(g_cleanup.parent_fd, g_cleanup.staging.data(), AT_REMOVEDIR);
    }
    ::unlinkat(g_cleanup.parent_fd, g_cleanup.lock.data(), 0);
  }
  errno = saved;
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

void install_signal_cleanup() {
  static const bool installed = [] {
    for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
      struct sigaction sa {};
      sa.sa_handler = cleanup_and_die;
      sigemptyset(&sa.sa_mask);
      sa.sa_flags = 0;
      struct sigaction old {};
      // A signal that is ignored (nohup, a batch system) stays ignored.
      if (::sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
      ::sigaction(sig, &sa, nullptr);
    }
    // A write beyond RLIMIT_FSIZE then fails with EFBIG and is reported, instead
    // of killing the process with its temporaries in place.
    ::signal(SIGXFSZ, SIG_IGN);
    return true;
  }();
  (void)installed;
}

void copy_name(std::array<char, kMaxName>& to, const std::string& from) {
  const std::size_t n = std::min(from.size(), kMaxName - 1);
  std::memcpy(to.data(), from.data(), n);
  to[n] = '\0';
}

std::string random_suffix() {
  static constexpr char kChars[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789";
  std::array<unsigned char, 6> bytes{};
  if (::getrandom(bytes.data(), bytes.size(), 0) != static_cast<ssize_t>(bytes.size())) {
    // Unlikely (no entropy source): the pid and the clock still make names that mkdirat checks.
    const auto seed = static_cast<unsigned long>(::getpid()) ^ static_cast<unsigned long>(std::time(nullptr));
    for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<unsigned char>(seed >> (5U * i));
  }
  std::string s;
  for (const unsigned char b : bytes) s.push_back(kChars[b % (sizeof(kChars) - 1)]);
  return s;
}

/// --out split into its parent (text, "" for the current directory) and its
/// last component, trailing slashes dropped.
void split_out(const std::string& out, std::string& parent, std::string& leaf) {
  std::string p = out;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const std::size_t slash = p.rfind('/');
  if (slash == std::string::npos) {
    parent.clear();
    leaf = p;
  } else {
    parent = slash == 0 ? "/" : p.substr(0, slash);
    leaf = p.substr(slash + 1);
  }
}

std::vector<std::string> components(const std::string& path) {
  std::vector<std::string> parts;
  std::string cur;
  for (const char c : path) {
    if (c == '/') {
      if (!cur.empty()) parts.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(c);
    }
  }
  if (!cur.empty()) parts.push_back(cur);
  return parts;
}

/// errno of a step on --out as bad input (exit 2) or a failure (exit 1).
[[noreturn]] void fail_on(const std::string& out, const std::string& what, int e) {
  const std::string msg = "--out: " + quote_input(out, 200) + ": " + what + ": " + errno_text(e);
  switch (e) {
    case EACCES:
    case EPERM:
    case EROFS:
    case ENOTDIR:
    case ENOENT:
    case ELOOP:
    case ENAMETOOLONG:
    case EEXIST: throw OutputDirError(msg);
    default: throw std::runtime_error(msg);
  }
}

}  // namespace

// ---------------------------------------------------------------------------

struct ResultDirectory::State {
  std::string out;  ///< as the user gave it (for messages)
  const ResultKind* kind = nullptr;
  std::ostream* log = nullptr;
  Fd parent;                       ///< --out's parent, opened once
  struct stat parent_st {};
  std::string leaf;                ///< --out's last component
  std::string lock_name;           ///< .LEAF.lock
  Fd lock;
  std::string staging_name;        ///< .LEAF.tmp-XXXXXX
  Fd staging;
  fs::path staging_path;
  std::vector<std::pair<Fd, std::string>> created;  ///< parents we made: (their parent, name)
  bool committed = false;

  [[nodiscard]] std::string shown() const { return quote_input(out, 200); }

  /// Opens the parent, creating what is missing (plain names only).
  void open_parent(const std::string& parent_text) {
    Fd fd(::open(parent_text.empty() || parent_text[0] != '/' ? "." : "/", kDirFlags));
    if (!fd.ok()) fail_on(out, "cannot open the directory", errno);
    const std::vector<std::string> parts = components(parent_text);
    for (std::size_t i = 0; i < parts.size(); ++i) {
      const std::string& c = parts[i];
      if (c == ".") continue;
      Fd next(::openat(fd.get(), c.c_str(), kDirFlags));
      if (!next.ok() && errno == ENOENT) {
        for (std::size_t j = i; j < parts.size(); ++j) {
          if (parts[j] == "..") {
            throw OutputDirError("--out: " + shown() + ": " + quote_input(c) + " does not exist, so a '..' after it " +
                                 "means nothing; write the path without it");
          }
        }
        if (::mkdirat(fd.get(), c.c_str(), 0777) == 0) {  // (EEXIST: another process made it just now)
          created.emplace_back(Fd(::openat(fd.get(), ".", kDirFlags)), c);
        } else if (errno != EEXIST) {
          fail_on(out, "cannot create " + quote_input(c), errno);
        }
        next.reset(::openat(fd.get(), c.c_str(), kDirFlags));
      }
      if (!next.ok()) fail_on(out, "cannot open " + quote_input(c), errno);
      fd = std::move(next);
    }
    parent = std::move(fd);
    if (::fstat(parent.get(), &parent_st) != 0) fail_on(out, "cannot stat the parent directory", errno);
  }

  /// Takes the lock, or refuses at once.
  void take_lock() {
    for (int attempt = 0; attempt < 100; ++attempt) {
      Fd fd(::openat(parent.get(), lock_name.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0666));
      if (!fd.ok()) fail_on(out, "cannot create the lock file " + quote_input(lock_name), errno);
      if (::flock(fd.get(), LOCK_EX | LOCK_NB) != 0) {
        if (errno != EWOULDBLOCK) fail_on(out, "cannot lock " + quote_input(lock_name), errno);
        std::array<char, 64> buf{};
        const ssize_t n = ::pread(fd.get(), buf.data(), buf.size() - 1, 0);
        std::string holder = n > 0 ? std::string(buf.data(), static_cast<std::size_t>(n)) : std::string();
        while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
        throw OutputDirError("--out: " + shown() + " is being written by another run" +
                             (holder.empty() ? std::string() : " (" + printable_line(holder, 60) + ")") +
                             "; wait for it or choose another directory");
      }
      // Locked: but is it still the file under that name (a finishing run
      // unlinks its lock while holding it)?
      struct stat a {};
      struct stat b {};
      if (::fstat(fd.get(), &a) == 0 && ::fstatat(parent.get(), lock_name.c_str(), &b, AT_SYMLINK_NOFOLLOW) == 0 &&
          identity(a) == identity(b) && S_ISREG(a.st_mode)) {
        // Who holds it, for the message a second writer gets: this program's name (ballwheel-sim,
        // ballwheel-link) and pid.
        const std::string who = std::string(program_invocation_short_name) + " pid " + std::to_string(::getpid()) + "\n";
        if (::ftruncate(fd.get(), 0) != 0 || ::pwrite(fd.get(), who.data(), who.size(), 0) < 0) {
          fail_on(out, "cannot write the lock file", errno);
        }
        lock = std::move(fd);
        return;
      }
    }
    throw std::runtime_error("--out: " + shown() + ": the lock file keeps changing; try again");
  }

  /// Step 1's check of the existing --out. Returns its identity (false: absent).
  bool check_existing(Identity& id) const {
    struct stat st {};
    if (::fstatat(parent.get(), leaf.c_str(), &st, AT_SYMLINK_NOFOLLOW) != 0) {
      if (errno == ENOENT) return false;
      fail_on(out, "cannot stat it", errno);
    }
    if (S_ISLNK(st.st_mode)) {
      throw OutputDirError("--out: " + shown() + " is a symbolic link; give the directory it points to (or "
                           "another name): a result replaces the directory itself, never through a link");
    }
    if (!S_ISDIR(st.st_mode)) throw OutputDirError("--out: " + shown() + " exists and is not a directory");
    if (is_mount_point(parent.get(), leaf.c_str(), st, parent_st)) {
      throw OutputDirError("--out: " + shown() + " is a mount point: a result replaces its directory by a rename, "
                           "which a mount point cannot take; give a directory inside it");
    }
    Fd dir(::openat(parent.get(), leaf.c_str(), kDirFlags | O_NOFOLLOW));
    if (!dir.ok()) fail_on(out, "cannot open it", errno);
    std::vector<std::string> names;
    if (!list_directory(dir.get(), names)) fail_on(out, "cannot list it", errno);
    bool has_marker = false;
    for (const std::string& n : names) {
      struct stat e {};
      const bool regular = ::fstatat(dir.get(), n.c_str(), &e, AT_SYMLINK_NOFOLLOW) == 0 && S_ISREG(e.st_mode);
      if (!regular || !known_file(*kind, n)) {
        throw OutputDirError("--out: " + shown() + " exists and holds " + quote_input(n) +
                             (regular ? "" : " (not a plain file)") + ", so it is not a " + kind->name +
                             " result to replace; choose another directory");
      }
      has_marker = has_marker || n == kind->marker;
    }
    if (!has_marker && !names.empty()) {
      throw OutputDirError("--out: " + shown() + " exists and has no " + kind->marker + ", so it is not a " +
                           kind->name + " result to replace; choose another directory");
    }
    id = identity(st);
    return true;
  }

  /// Removes .LEAF.tmp-* and .LEAF.old-* left by killed runs (under the lock:
  /// no live writer), if they hold nothing but our files.
  void remove_stale() const {
    std::vector<std::string> names;
    if (!list_directory(parent.get(), names)) return;
    const std::string tmp_prefix = "." + leaf + ".tmp-";
    const std::string old_prefix = "." + leaf + ".old-";
    for (const std::string& n : names) {
      const bool ours = (n.rfind(tmp_prefix, 0) == 0 && n.size() == tmp_prefix.size() + 6) ||
                        (n.rfind(old_prefix, 0) == 0 && n.size() == old_prefix.size() + 6);
      if (!ours) continue;
      struct stat st {};
      if (::fstatat(parent.get(), n.c_str(), &st, AT_SYMLINK_NOFOLLOW) != 0 || !S_ISDIR(st.st_mode)) continue;
      Fd dir(::openat(parent.get(), n.c_str(), kDirFlags | O_NOFOLLOW));
      std::vector<std::string> inside;
      if (!dir.ok() || !list_directory(dir.get(), inside)) continue;
      const bool only_ours = std::all_of(inside.begin(), inside.end(), [&](const std::string& f) {
        struct stat e {};
        return (known_file(*kind, f) || f == kStagingMarker || f == kPlotLog) &&
               ::fstatat(dir.get(), f.c_str(), &e, AT_SYMLINK_NOFOLLOW) == 0 && S_ISREG(e.st_mode);
      });
      if (!only_ours) {
        if (log != nullptr) {
          *log << "ballwheel-sim: note: left " << quote_input(n) << " beside --out: it holds files that are "
               << "not a " << kind->name << " result's\n";
        }
        continue;
      }
      remove_our_files(parent.get(), n, *kind);
    }
  }

  void make_staging() {
    for (int attempt = 0; attempt < 100; ++attempt) {
      const std::string name = "." + leaf + ".tmp-" + random_suffix();
      // Named for the signal handler before it exists: a signal from here on removes it.
      g_cleanup.active.store(false);
      copy_name(g_cleanup.staging, name);
      g_cleanup.active.store(true);
      if (::mkdirat(parent.get(), name.c_str(), 0777) != 0) {  // the umask applies
        if (errno == EEXIST) continue;
        fail_on(out, "cannot create a directory beside it", errno);
      }
      staging_name = name;
      staging.reset(::openat(parent.get(), name.c_str(), kDirFlags | O_NOFOLLOW));
      if (!staging.ok()) fail_on(out, "cannot open " + quote_input(name), errno);
      const Fd marker(::openat(staging.get(), kStagingMarker, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666));
      if (!marker.ok()) fail_on(out, "cannot write in " + quote_input(name), errno);
      return;
    }
    throw std::runtime_error("--out: " + shown() + ": cannot find a free temporary name beside it");
  }

  /// The parent's absolute path as the kernel knows it (for the file paths
  /// handed to streams and gnuplot).
  [[nodiscard]] fs::path parent_path() const {
    std::error_code ec;
    const fs::path p = fs::read_symlink("/proc/self/fd/" + std::to_string(parent.get()), ec);
    if (!ec && p.is_absolute()) return p;
    std::string text;
    std::string leaf_unused;
    split_out(out, text, leaf_unused);
    return fs::absolute(text.empty() ? fs::path(".") : fs::path(text));
  }

  /// From the moment the lock is held: a signal removes it (and the staging
  /// directory, once named). (Between the lock file's creation and this, a
  /// signal leaves the file: the next run takes it over and removes it.)
  void activate_cleanup() {
    std::size_t n = 0;
    for (const std::string& f : kind->files) {
      if (n < kMaxCleanupFiles) copy_name(g_cleanup.files[n++], f);
    }
    if (n < kMaxCleanupFiles) copy_name(g_cleanup.files[n++], kStagingMarker);
    if (n < kMaxCleanupFiles) copy_name(g_cleanup.files[n++], kPlotLog);
    g_cleanup.file_count = n;
    g_cleanup.parent_fd = parent.get();
    g_cleanup.staging[0] = '\0';
    copy_name(g_cleanup.lock, lock_name);
    g_cleanup.child.store(0);
    g_cleanup.active.store(true);
  }

  void release_lock() {
    if (!lock.ok()) return;
    g_cleanup.active.store(false);
    ::unlinkat(parent.get(), lock_name.c_str(), 0);  // while holding it (take_lock() checks for this)
    lock.reset();
  }
};

ResultDirectory::ResultDirectory(const std::string& out, const ResultKind& kind, std::ostream* log)
    : st_(std::make_unique<State>()) {
  State& s = *st_;
  s.out = out;
  s.kind = &kind;
  s.log = log;
  if (out.empty()) throw OutputDirError("--out: the output directory must not be empty");
  std::string parent_text;
  split_out(out, parent_text, s.leaf);
  if (s.leaf.empty() || s.leaf == "." || s.leaf == ".." || s.leaf == "/") {
    throw OutputDirError("--out: " + s.shown() + " does not name a directory of its own (it ends in " +
                         quote_input(s.leaf.empty() ? "/" : s.leaf) +
                         "); name the result directory, e.g. " + quote_input(parent_text.empty() ? "run1" : parent_text + "/run1"));
  }
  if (s.leaf.size() > 200) throw OutputDirError("--out: " + s.shown() + ": the last name is longer than 200 bytes");
  s.lock_name = "." + s.leaf + ".lock";
  install_signal_cleanup();
  try {
    s.open_parent(parent_text);
    Identity id;
    (void)s.check_existing(id);  // refuse before creating anything beside it
    s.take_lock();
    s.activate_cleanup();
    (void)s.check_existing(id);  // again, now that nobody else of ours writes it
    s.remove_stale();
    s.make_staging();
    s.staging_path = s.parent_path() / s.staging_name;
  } catch (...) {
    if (!s.staging_name.empty()) remove_our_files(s.parent.get(), s.staging_name, kind);
    s.release_lock();
    for (auto it = s.created.rbegin(); it != s.created.rend(); ++it) {
      ::unlinkat(it->first.get(), it->second.c_str(), AT_REMOVEDIR);  // only if empty
    }
    throw;
  }
}

ResultDirectory::~ResultDirectory() {
  if (!st_) return;
  State& s = *st_;
  if (!s.committed) {
    if (!s.staging_name.empty()) remove_our_files(s.parent.get(), s.staging_name, *s.kind);
    s.release_lock();
    for (auto it = s.created.rbegin(); it != s.created.rend(); ++it) {
      ::unlinkat(it->first.get(), it->second.c_str(), AT_REMOVEDIR);  // only if empty
    }
  }
}

const fs::path& ResultDirectory::staging() const { return st_->staging_path; }

namespace {

void sync_file(int dir_fd, const std::string& name, const std::string& shown) {
  const Fd fd(::openat(dir_fd, name.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW));
  if (!fd.ok() || ::fsync(fd.get()) != 0) {
    throw std::runtime_error("cannot write " + shown + ": " + errno_text(errno));
  }
}

}  // namespace

void ResultDirectory::write_file(const std::string& name, const std::function<void(std::ostream&)>& write) const {
  const fs::path p = st_->staging_path / name;
  const std::string shown = quote_input(name) + " in " + quote_input(st_->staging_path.string(), 200);
  errno = 0;
  {
    std::ofstream f(p, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("cannot create " + shown + ": " + errno_text(errno));
    write(f);
    f.flush();
    if (!f) throw std::runtime_error("cannot write " + shown + ": " + errno_text(errno != 0 ? errno : EIO));
    f.close();
    if (!f) throw std::runtime_error("cannot write " + shown + ": " + errno_text(errno != 0 ? errno : EIO));
  }
  sync_file(st_->staging.get(), name, shown);
}

void ResultDirectory::write_file(const std::string& name, const std::string& text) const {
  write_file(name, [&](std::ostream& os) { os << text; });
}

namespace {

/// A PNG from its signature to its IEND chunk (gnuplot on a full disk leaves
/// an empty or a cut file and may still exit 0).
bool whole_png(int dir_fd, const std::string& name) {
  const Fd fd(::openat(dir_fd, name.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW));
  struct stat st {};
  if (!fd.ok() || ::fstat(fd.get(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_size < 8 + 25 + 12) return false;
  static constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  static constexpr unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  std::array<unsigned char, 12> head{};
  std::array<unsigned char, 12> tail{};
  if (::pread(fd.get(), head.data(), 8, 0) != 8 || std::memcmp(head.data(), kSignature, 8) != 0) return false;
  if (::pread(fd.get(), tail.data(), 12, st.st_size - 12) != 12 || std::memcmp(tail.data(), kIend, 12) != 0) {
    return false;
  }
  return true;
}

std::string first_line_of(int dir_fd, const char* name) {
  const Fd fd(::openat(dir_fd, name, O_RDONLY | O_CLOEXEC | O_NOFOLLOW));
  if (!fd.ok()) return "";
  std::array<char, 4096> buf{};
  const ssize_t n = ::read(fd.get(), buf.data(), buf.size());
  if (n <= 0) return "";
  std::istringstream lines(std::string(buf.data(), static_cast<std::size_t>(n)));
  std::string line;
  std::string last_nonempty;
  while (std::getline(lines, line)) {
    // gnuplot echoes the offending script line, then a caret line, then the message.
    const bool marker_only = line.find_first_not_of(" \t^") == std::string::npos;
    if (!marker_only) last_nonempty = line;
  }
  return last_nonempty;
}

}  // namespace

bool ResultDirectory::plot(const std::string& script, const std::vector<std::string>& pngs, std::ostream* log) const {
  const std::string gnuplot = find_on_path("gnuplot");
  if (gnuplot.empty()) {
    if (log != nullptr) {
      *log << "ballwheel-sim: gnuplot not found on PATH: no PNG written (the other files and " << script
           << " are)\n";
    }
    return false;
  }
  const int dir = st_->staging.get();
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addfchdir_np(&actions, dir);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, kPlotLog, O_WRONLY | O_CREAT | O_TRUNC, 0666);
  posix_spawn_file_actions_adddup2(&actions, 2, 1);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t defaults;
  sigemptyset(&defaults);
  for (const int sig : {SIGINT, SIGTERM, SIGHUP, SIGPIPE, SIGXFSZ}) sigaddset(&defaults, sig);
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigdefault(&attr, &defaults);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETSIGMASK);
  std::string arg0 = gnuplot;
  std::string arg1 = script;
  char* argv[] = {arg0.data(), arg1.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, gnuplot.c_str(), &actions, &attr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) throw std::runtime_error("cannot start " + quote_input(gnuplot, 200) + ": " + errno_text(rc));
  g_cleanup.child.store(pid);
  int status = 0;
  pid_t waited = 0;
  do {
    waited = ::waitpid(pid, &status, 0);
  } while (waited < 0 && errno == EINTR);
  g_cleanup.child.store(0);
  const std::string complaint = first_line_of(dir, kPlotLog);
  ::unlinkat(dir, kPlotLog, 0);
  if (waited >= 0 && WIFEXITED(status) && WEXITSTATUS(status) == 1 && !complaint.empty()) {
    // gnuplot refused a command of the script (its exit status 1, with its
    // complaint): the figures from the first one not drawn on are missing.
    // The files written so far are whole; what is cut short is removed.
    std::string failed;
    for (const std::string& png : pngs) {
      if (whole_png(dir, png)) {
        sync_file(dir, png, png);
      } else {
        if (failed.empty()) failed = png;
        ::unlinkat(dir, png.c_str(), 0);
      }
    }
    if (!failed.empty()) {
      throw PlotError("gnuplot stopped on " + script + " at " + failed + ": " + quote_input(complaint, 160), failed);
    }
  }
  if (waited < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const std::string how = waited >= 0 && WIFSIGNALED(status) ? "killed by signal " + std::to_string(WTERMSIG(status))
                            : waited >= 0 ? "exit status " + std::to_string(WEXITSTATUS(status))
                                          : std::string("lost");
    throw std::runtime_error("gnuplot failed on " + script + " (" + how + ")" +
                             (complaint.empty() ? std::string() : ": " + quote_input(complaint, 160)) +
                             "; the previous result, if any, is kept");
  }
  for (const std::string& png : pngs) {
    if (!whole_png(dir, png)) {
      throw std::runtime_error("gnuplot left " + png + " missing, empty or cut short (a full disk?)" +
                               (complaint.empty() ? std::string() : ": " + quote_input(complaint, 160)) +
                               "; the previous result, if any, is kept");
    }
    sync_file(dir, png, png);
  }
  return true;
}

void ResultDirectory::commit() {
  State& s = *st_;
  // The staging directory complete: without our marker, synced.
  if (::unlinkat(s.staging.get(), kStagingMarker, 0) != 0 && errno != ENOENT) {
    throw std::runtime_error("cannot finish " + quote_input(s.staging_name) + ": " + errno_text(errno));
  }
  if (::fsync(s.staging.get()) != 0) {
    throw std::runtime_error("cannot sync " + quote_input(s.staging_name) + ": " + errno_text(errno));
  }
  Identity checked;
  const bool exists = s.check_existing(checked);  // again: a long run gives time for changes
  const char* staging = s.staging_name.c_str();
  const char* leaf = s.leaf.c_str();
  const int p = s.parent.get();
  if (!exists) {
    if (::renameat2(p, staging, p, leaf, RENAME_NOREPLACE) != 0) {
      if (errno != EINVAL && errno != ENOSYS) {
        throw std::runtime_error("cannot rename the result into " + s.shown() + ": " + errno_text(errno));
      }
      if (::renameat(p, staging, p, leaf) != 0) {  // a file system without renameat2's flags
        throw std::runtime_error("cannot rename the result into " + s.shown() + ": " + errno_text(errno));
      }
    }
  } else if (::renameat2(p, staging, p, leaf, RENAME_EXCHANGE) == 0) {
    // The previous result is under the staging name now: is it the one checked?
    struct stat st {};
    if (::fstatat(p, staging, &st, AT_SYMLINK_NOFOLLOW) != 0 || !(identity(st) == checked)) {
      ::renameat2(p, staging, p, leaf, RENAME_EXCHANGE);  // put it back
      throw std::runtime_error("--out: " + s.shown() + " changed while the result was being written; nothing "
                               "was replaced");
    }
    if (!remove_our_files(p, s.staging_name, *s.kind) && s.log != nullptr) {
      *s.log << "ballwheel-sim: note: the previous result is left in " << quote_input(s.staging_name)
             << " beside --out: something that is not a result's file appeared in it\n";
    }
  } else {
    if (errno != EINVAL && errno != ENOSYS) {
      throw std::runtime_error("cannot swap the result into " + s.shown() + ": " + errno_text(errno));
    }
    // No RENAME_EXCHANGE here (e.g. some network file systems): two renames,
    // between which --out is briefly absent; a crash there leaves the
    // previous result as .LEAF.old-XXXXXX, which the next run removes.
    std::string old;
    for (int attempt = 0; attempt < 100 && old.empty(); ++attempt) {
      const std::string name = "." + s.leaf + ".old-" + random_suffix();
      struct stat st {};
      if (::fstatat(p, name.c_str(), &st, AT_SYMLINK_NOFOLLOW) != 0 && errno == ENOENT) old = name;
    }
    if (old.empty() || ::renameat(p, leaf, p, old.c_str()) != 0) {
      throw std::runtime_error("cannot move the previous result aside: " + errno_text(errno));
    }
    if (::renameat(p, staging, p, leaf) != 0) {
      const int e = errno;
      ::renameat(p, old.c_str(), p, leaf);
      throw std::runtime_error("cannot rename the result into " + s.shown() + ": " + errno_text(e));
    }
    remove_our_files(p, old, *s.kind);
  }
  s.committed = true;
  ::fsync(p);
  s.release_lock();
}

TemporaryFiles::TemporaryFiles(const std::vector<std::string>& files, const std::string& dir) {
  if (files.size() > kMaxFiles || dir.size() >= PATH_MAX) {
    throw std::logic_error("TemporaryFiles: at most " + std::to_string(kMaxFiles) + " paths shorter than PATH_MAX");
  }
  for (const std::string& f : files) {
    if (f.size() >= PATH_MAX || f.empty() || f.front() != '/') throw std::logic_error("TemporaryFiles: an absolute path");
  }
  if (g_temporary.active.load()) throw std::logic_error("TemporaryFiles: one at a time");
  install_signal_cleanup();
  for (std::size_t i = 0; i < files.size(); ++i) {
    std::memcpy(g_temporary.files[i].data(), files[i].c_str(), files[i].size() + 1);
  }
  g_temporary.file_count = files.size();
  std::memcpy(g_temporary.dir.data(), dir.c_str(), dir.size() + 1);
  g_temporary.active.store(true);
}

TemporaryFiles::~TemporaryFiles() { g_temporary.active.store(false); }

SignalDeferral::SignalDeferral() {
  install_signal_cleanup();
  g_deferrals.fetch_add(1);
}

SignalDeferral::~SignalDeferral() {
  if (g_deferrals.fetch_sub(1) == 1) g_pending = 0;
}

int SignalDeferral::pending() { return static_cast<int>(g_pending); }

std::string find_on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return "";
  std::string_view rest(path);
  while (true) {
    const std::size_t colon = rest.find(':');
    const std::string dir(rest.substr(0, colon));
    if (!dir.empty() && dir.front() == '/') {
      const std::string candidate = dir + "/" + name;
      struct stat st {};
      if (::access(candidate.c_str(), X_OK) == 0 && ::stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode)) {
        return candidate;
      }
    }
    if (colon == std::string_view::npos) break;
    rest.remove_prefix(colon + 1);
  }
  return "";
}

std::string shortest(double v) {
  std::array<char, 32> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), res.ptr);
}

bool flush_stdout() {
  errno = 0;
  std::cout.flush();  // (through stdout's buffer: cout is synchronised with stdio)
  int e = errno;
  if (std::fflush(stdout) != 0 && e == 0) e = errno;
  const bool ok = !std::cout.bad() && std::ferror(stdout) == 0;
  if (!ok) errno = e != 0 ? e : EIO;  // EIO: a write failed earlier, its errno is gone
  return ok;
}

}  // namespace ballwheel::sim

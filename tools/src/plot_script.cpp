#include "liwo/tools/plot_script.hpp"

#include <fmt/format.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <system_error>

extern char** environ;

#ifndef LIWO_PLOT_PYTHON
#define LIWO_PLOT_PYTHON "/usr/bin/python3"
#endif

namespace liwo::plot {

namespace {

constexpr int kExitNoMatplotlib = 3;  // liwo-plot's status when matplotlib or numpy cannot be imported

constexpr const char* kInstall =
    "apt-get install python3-matplotlib python3-numpy, or LIWO_PYTHON=an interpreter that has matplotlib and "
    "numpy";

std::string envOr(const char* name, std::string fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::string(v) : fallback;
}

}  // namespace

std::filesystem::path scriptPath() {
  const std::string env = envOr("LIWO_PLOT_SCRIPT", "");
  if (!env.empty()) return env;
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::runtime_error("cannot find the running executable (/proc/self/exe): " + ec.message());
  return exe.parent_path() / "liwo-plot";
}

std::string interpreter() {
  return envOr("LIWO_PYTHON", LIWO_PLOT_PYTHON);
}

void run(const std::vector<std::string>& args) {
  const std::filesystem::path script = scriptPath();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(script, ec))
    throw std::runtime_error(fmt::format(
        "the plot script {} is missing (it is built and installed next to the liwo tools; LIWO_PLOT_SCRIPT may "
        "name another copy); the plots also need Python 3 with matplotlib: {}",
        script.string(), kInstall));
  const std::string python = interpreter();
  std::vector<std::string> words{python, script.string()};
  words.insert(words.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());
  argv.push_back(nullptr);

  std::fflush(stdout);  // our lines first, then the script's
  std::fflush(stderr);
  pid_t pid = 0;
  const bool search = python.find('/') == std::string::npos;
  const int err = search ? posix_spawnp(&pid, python.c_str(), nullptr, nullptr, argv.data(), environ)
                         : posix_spawn(&pid, python.c_str(), nullptr, nullptr, argv.data(), environ);
  if (err != 0)
    throw std::runtime_error(
        fmt::format("cannot run the Python interpreter {} ({}); the plots need Python 3 with matplotlib: {}",
                    python, std::strerror(err), kInstall));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR)
      throw std::runtime_error(fmt::format("waiting for {}: {}", script.string(), std::strerror(errno)));
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return;
  if (WIFEXITED(status) && WEXITSTATUS(status) == kExitNoMatplotlib)
    throw std::runtime_error(fmt::format("{} cannot import matplotlib or numpy: {}", python, kInstall));
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127)  // exec failed in the child (C libraries before glibc 2.24)
    throw std::runtime_error(fmt::format(
        "cannot run the Python interpreter {}; the plots need Python 3 with matplotlib: {}", python, kInstall));
  if (WIFSIGNALED(status))
    throw std::runtime_error(fmt::format("{} was killed by signal {}", script.string(), WTERMSIG(status)));
  throw std::runtime_error(
      fmt::format("{} failed (exit status {}, its message is above)", script.string(), WEXITSTATUS(status)));
}

std::filesystem::path sidecar(const std::filesystem::path& figure, std::string_view suffix) {
  std::filesystem::path p = figure;
  p.replace_extension();
  p += std::string(suffix);
  return p;
}

}  // namespace liwo::plot

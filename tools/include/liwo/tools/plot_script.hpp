#pragma once
// The figures of liwo-eval --plot and liwo-latency --histogram/--timeline are drawn by the Python script
// liwo-plot (tools/plot/liwo-plot, matplotlib): the C++ tools write the data files, then run it. docs/plotting.md.
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace liwo::plot {

// The script: $LIWO_PLOT_SCRIPT when set, else liwo-plot next to the running executable (build/<preset>/tools/
// in the build tree, bin/ in the install tree).
std::filesystem::path scriptPath();

// The Python interpreter that runs it: $LIWO_PYTHON when set (a path, or a name looked up in PATH), else the
// LIWO_PLOT_PYTHON configured at build time (default /usr/bin/python3, the one Debian's python3-matplotlib
// is for).
std::string interpreter();

// Runs `interpreter() scriptPath() args...` and waits; its messages go to this process's stderr. Throws
// std::runtime_error with what to do (naming python3-matplotlib) when the script or the interpreter is
// missing, when matplotlib or numpy cannot be imported (the script's exit status 3), or when the script fails.
void run(const std::vector<std::string>& args);

// A data file next to a figure: ("out/lio.png", ".aligned.tum") -> "out/lio.aligned.tum".
std::filesystem::path sidecar(const std::filesystem::path& figure, std::string_view suffix);

}  // namespace liwo::plot

// Test helpers for running the hvr binary (HVR_BINARY) and reading what it wrote.
#pragma once

#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace hvr::test {

struct CliResult {
  int code;
  std::string out, err;
};

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// `hvr ARGS`, its stdout and stderr kept in `dir` (out.txt, err.txt); the exit code, or -1 when
// the process did not exit normally.
inline CliResult run_hvr(const std::string& args, const std::filesystem::path& dir) {
  const std::string cmd =
      std::string(HVR_BINARY) + " " + args + " >" + (dir / "out.txt").string() + " 2>" + (dir / "err.txt").string();
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(dir / "out.txt"), slurp(dir / "err.txt")};
}

inline int lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

}  // namespace hvr::test

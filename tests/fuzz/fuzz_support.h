// What the fuzz targets share: each input goes to a file of the reader's kind in a private
// folder, and the one exception bad input may raise is InputError (the contract: one clear line,
// exit code 2). Anything else escapes, and libFuzzer (or the replay driver) reports it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "core/errors.h"
#include "core/memory_budget.h"

namespace hvr::fuzz {

// A budget small enough that no input makes the fuzzer allocate or compute for long.
inline void limit_memory() { set_memory_budget(std::uint64_t{64} << 20); }

inline std::filesystem::path scratch() {
  static const std::filesystem::path dir = [] {
    const auto d = std::filesystem::temp_directory_path() / ("hvr-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline std::filesystem::path write(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const auto path = scratch() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

template <class F>
int expect_input_errors_only(F&& f) {
  try {
    f();
  } catch (const InputError&) {
  }
  return 0;
}

}  // namespace hvr::fuzz

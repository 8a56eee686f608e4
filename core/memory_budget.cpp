// The memory budget (core/memory_budget.h).
#include "core/memory_budget.h"

#include <atomic>
#include <cctype>
#include <cstdlib>
#include <sstream>

#include <unistd.h>

#include "core/errors.h"

namespace hvr {

namespace {

std::atomic<std::uint64_t> g_override{0};

std::uint64_t default_budget() {
  if (const char* env = std::getenv("HVR_MEMORY_BUDGET"); env != nullptr && *env != '\0')
    return parse_memory_size(env, "HVR_MEMORY_BUDGET");
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return std::uint64_t{1} << 32;  // unknown: 4 GiB
  return static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page) / 2;
}

}  // namespace

std::uint64_t parse_memory_size(std::string_view text, std::string_view what) {
  std::size_t i = 0;
  std::uint64_t value = 0;
  while (i < text.size() && std::isdigit(static_cast<unsigned char>(text[i]))) {
    const std::uint64_t digit = static_cast<std::uint64_t>(text[i] - '0');
    if (value > (UINT64_MAX - digit) / 10) throw InputError(std::string(what) + ": \"" + std::string(text) + "\" is too large");
    value = value * 10 + digit;
    ++i;
  }
  int shift = 0;
  if (i + 1 == text.size()) {
    switch (std::toupper(static_cast<unsigned char>(text[i]))) {
      case 'K': shift = 10; break;
      case 'M': shift = 20; break;
      case 'G': shift = 30; break;
      default: shift = -1;
    }
    ++i;
  }
  if (i == 0 || i != text.size() || shift < 0 || value == 0 || value > (UINT64_MAX >> shift))
    throw InputError(std::string(what) + ": \"" + std::string(text) +
                     "\" is not a positive size in bytes (a K, M or G suffix allowed)");
  return value << shift;
}

std::uint64_t memory_budget() {
  const std::uint64_t o = g_override.load();
  if (o != 0) return o;
  static const std::uint64_t budget = default_budget();
  return budget;
}

void set_memory_budget(std::uint64_t bytes) { g_override.store(bytes); }

void check_memory(std::uint64_t bytes, std::string_view what) {
  const std::uint64_t budget = memory_budget();
  if (bytes <= budget) return;
  std::ostringstream out;
  out << what << ": needs " << bytes << " bytes, more than the memory budget of " << budget
      << " (set HVR_MEMORY_BUDGET or --memory-budget to change it)";
  throw InputError(out.str());
}

}  // namespace hvr

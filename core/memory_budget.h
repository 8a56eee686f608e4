// The memory budget every allocation sized by outside input is checked against before it is made,
// so a small header claiming a huge volume is an input error, not an allocation failure or the
// OOM killer. Default: half the physical memory; HVR_MEMORY_BUDGET (bytes, or with a K/M/G
// suffix) or `hvr --memory-budget` overrides it.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace hvr {

std::uint64_t memory_budget();
// 0 restores the default. InputError for a text that is not a size.
void set_memory_budget(std::uint64_t bytes);
std::uint64_t parse_memory_size(std::string_view text, std::string_view what);

// InputError "<what>: needs N bytes, more than the memory budget of M (...)" when bytes > budget.
void check_memory(std::uint64_t bytes, std::string_view what);

}  // namespace hvr

// Test helpers for refusals: the message of an expected InputError, a fixed memory budget.
#pragma once

#include <cstdint>
#include <exception>
#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/memory_budget.h"

namespace hvr::test {

// Runs `f`, which must throw InputError, and returns the message ("" after a test failure).
inline std::string input_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got another exception: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return "";
}

// A fixed memory budget for a test, so that what is refused does not depend on the machine.
struct ScopedBudget {
  explicit ScopedBudget(std::uint64_t bytes) { set_memory_budget(bytes); }
  ~ScopedBudget() { set_memory_budget(0); }
  ScopedBudget(const ScopedBudget&) = delete;
  ScopedBudget& operator=(const ScopedBudget&) = delete;
};

}  // namespace hvr::test

// Error types shared by every module: InputError (bad input, exit 2), RuntimeError (exit 1),
// and the internal-invariant checks HVR_CHECK / HVR_CHECK_EQ.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace hvr {

// Bad input from the user: a file, a scene key, a command-line value. `app/` prints it and exits 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A failure at run time that is not the input's fault (I/O error, driver failure). Exit 1.
class RuntimeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A broken internal invariant: a bug in hvr, never the user's input.
class InvariantError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace detail {
template <class A, class B>
[[noreturn]] void check_eq_failed(const char* expr_a, const char* expr_b, const A& a, const B& b,
                                  const char* file, int line) {
  std::ostringstream out;
  out << file << ":" << line << ": check failed: " << expr_a << " == " << expr_b << " (" << a
      << " vs " << b << ")";
  throw InvariantError(out.str());
}
[[noreturn]] void check_failed(const char* expr, const char* file, int line);
}  // namespace detail

}  // namespace hvr

#define HVR_CHECK(cond) \
  do { if (!(cond)) ::hvr::detail::check_failed(#cond, __FILE__, __LINE__); } while (false)
#define HVR_CHECK_EQ(a, b)                                                          \
  do {                                                                              \
    const auto& hvr_a_ = (a);                                                       \
    const auto& hvr_b_ = (b);                                                       \
    if (!(hvr_a_ == hvr_b_))                                                        \
      ::hvr::detail::check_eq_failed(#a, #b, hvr_a_, hvr_b_, __FILE__, __LINE__);   \
  } while (false)

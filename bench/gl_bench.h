// What the GL benchmarks share: a context, or the benchmark skipped with the reason.
#pragma once

#include <exception>

#include <benchmark/benchmark.h>

#include "gl/context.h"
#include "gl/slice3d_renderer.h"

namespace hvr::bench {

// Creates (or reuses) the shared GL context and registers the GL methods; false, with the
// benchmark marked skipped, on a machine without one.
inline bool gl_available(benchmark::State& state) {
  try {
    gl::shared_context(gl::ContextKind::kAuto);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return false;
  }
  gl::register_methods();
  return true;
}

}  // namespace hvr::bench

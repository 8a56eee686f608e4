// GL failures: GlError (a runtime failure, exit 1) and the KHR_debug message collection that turns
// driver errors into GlError naming the operation.
#pragma once

#include <string>

#include "core/errors.h"

namespace hvr::gl {

class GlError : public RuntimeError {
 public:
  using RuntimeError::RuntimeError;
};

// Installs the KHR_debug callback on the current context (synchronous output, errors only).
void install_debug_output();
// Throws GlError("<operation>: <driver messages>") when the driver reported an error since the
// last check. The one place that reads glGetError.
void check(const std::string& operation);

}  // namespace hvr::gl

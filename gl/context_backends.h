// The backends behind create_context; each returns nullptr and says why when it cannot.
#pragma once

#include <memory>
#include <string>

#include "gl/context.h"

namespace hvr::gl {

std::unique_ptr<Context> create_egl_context(std::string& why);
std::unique_ptr<Context> create_osmesa_context(std::string& why);

}  // namespace hvr::gl

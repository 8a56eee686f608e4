// Hard cases 14 and 15 of shared/HARD-CASES.md: sliver and non-convex tetrahedral meshes.
#include "app/stress.h"

namespace hvr::app::stress {

void register_cases_14_15() {}

}  // namespace hvr::app::stress

// Hard cases 12, 13 and 16 of shared/HARD-CASES.md: RTVR gradients, the cubic ray-cell intersection, NaN and Inf voxels.
#include "app/stress.h"

namespace hvr::app::stress {

void register_cases_12_13_16() {}

}  // namespace hvr::app::stress

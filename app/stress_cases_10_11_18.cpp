// Hard cases 10, 11 and 18 of shared/HARD-CASES.md: depth unprojection, perspective sweep planes, quantised ranges.
#include "app/stress.h"

namespace hvr::app::stress {

void register_cases_10_11_18() {}

}  // namespace hvr::app::stress

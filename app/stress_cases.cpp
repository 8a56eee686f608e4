// The hard cases' registration: each file registers its share (case numbers from HARD-CASES.md).
#include "app/stress.h"

namespace hvr::app::stress {

void register_cases_1_to_9();
void register_cases_10_to_18();

void register_all_cases() {
  static bool done = false;
  if (done) return;
  done = true;
  register_cases_1_to_9();
  register_cases_10_to_18();
}

}  // namespace hvr::app::stress

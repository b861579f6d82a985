// The schedule of a solve: the footage and its tracks, then the level-by-level pass (pyramid x
// sweep x tree level), the joint refinement (after a retrack when asked), and the motion with its
// report.
#pragma once

#include "kagami/motion.hpp"
#include "solve/data.hpp"
#include "solve/model.hpp"

namespace kagami {

Motion run_schedule(const SolveModel& m, SolveData& d);

}  // namespace kagami

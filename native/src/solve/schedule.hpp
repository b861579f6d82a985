// The schedule of a solve: the footage and its tracks, then the level-by-level pass (pyramid x
// sweep x tree level), the joint refinement (after a retrack when asked), and the motion with its
// report.
#pragma once

#include "kagami/motion.hpp"
#include "solve/data.hpp"
#include "solve/model.hpp"
#include "solve/report.hpp"

namespace kagami {

// The motion, its report as JSON in motion.report and, when asked, as the struct in `report`.
Motion run_schedule(const SolveModel& m, SolveData& d, SolveReport* report = nullptr);

}  // namespace kagami

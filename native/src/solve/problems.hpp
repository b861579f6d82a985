// The two kinds of problem the schedule solves: one tree level of the level-by-level pass (paper
// §4.4: that level's links, their ancestors fixed) and the joint refinement of every link at once.
// Each builds its problem from the term adders, runs it and reports.
#pragma once

#include <vector>

#include "solve/ceres_run.hpp"
#include "solve/data.hpp"
#include "solve/model.hpp"

namespace kagami {

ProblemReport solve_level(const SolveModel& m, SolveData& d, int pyramid, int sweep, int level);
ProblemReport solve_joint(const SolveModel& m, SolveData& d);

// What every problem starts from: the views of the current spline, an empty problem and its terms
// in the order the report sums them.
struct ProblemSetup {
  ProblemSetup(const SolveModel& m, SolveData& d, const std::vector<const char*>& terms);
  Clock::time_point t0;
  ceres::Problem problem;
  TermIds ids;
  double point_weight;  // 1 / points_per_link
};

// Reports the built problem's residual counts and initial costs, then runs it for `iterations`;
// with `fit` false it is skipped ("skipped: no image terms"), its final costs the initial ones.
void finish_problem(ProblemSetup& p, const SolveModel& m, SolveData& d, int iterations, bool fit,
                    ProblemReport& rep);

}  // namespace kagami

// Running one Ceres problem: its terms' residual blocks by name, their costs, and the run itself
// (Options -> Solve -> Summary) into a plain ProblemReport.
#pragma once

#include <ceres/ceres.h>

#include <chrono>
#include <string>
#include <utility>
#include <vector>

#include "solve/progress.hpp"

namespace kagami {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start);

// A problem's residual blocks per term, in the order the report sums their costs.
class TermIds {
 public:
  explicit TermIds(const std::vector<const char*>& names);
  std::vector<ceres::ResidualBlockId>& operator[](const std::string& name);
  const std::vector<std::pair<std::string, std::vector<ceres::ResidualBlockId>>>& terms() const {
    return terms_;
  }

 private:
  std::vector<std::pair<std::string, std::vector<ceres::ResidualBlockId>>> terms_;
};

// Each term's cost and their total (no terms: the total alone).
struct TermCosts {
  std::vector<std::pair<std::string, double>> cost;
  double total = 0;
};

// One problem of the solve as the report holds it: a level of the level-by-level pass (pyramid,
// sweep, level, links) or the joint refinement.
struct ProblemReport {
  bool joint = false;
  int pyramid = -1, sweep = -1, level = -1;
  std::vector<std::string> links;
  std::vector<std::pair<std::string, size_t>> residuals;  // scalar residuals per term
  TermCosts initial, final_costs;
  int iterations = 0;
  std::string termination;  // empty: not run
  double seconds = 0;
};

// Each term's number of scalar residuals (a block may hold many: the joint refinement groups a
// link's points at a frame).
std::vector<std::pair<std::string, size_t>> residual_counts(const ceres::Problem& problem,
                                                            const TermIds& ids);
TermCosts term_costs(ceres::Problem& problem, const TermIds& ids, int threads);

// Levenberg-Marquardt on `problem` for at most `iterations` on `threads`, with progress as
// (rep.pyramid, rep.sweep, rep.level; -1 for the joint refinement) and cancellation after every
// iteration; fills rep's final costs, iterations, termination and seconds (from t0).
void run_problem(ceres::Problem& problem, const TermIds& ids, int iterations, int threads,
                 Progress& progress, Clock::time_point t0, ProblemReport& rep);

}  // namespace kagami

// Running one Ceres problem and reading its costs.
#include "solve/ceres_run.hpp"

#include <algorithm>
#include <functional>
#include <stdexcept>

namespace kagami {

namespace {

class IterationCallback : public ceres::IterationCallback {
 public:
  explicit IterationCallback(std::function<bool(const ceres::IterationSummary&)> f)
      : f_(std::move(f)) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    return f_(s) ? ceres::SOLVER_CONTINUE : ceres::SOLVER_ABORT;
  }

 private:
  std::function<bool(const ceres::IterationSummary&)> f_;
};

// The cost of some residual blocks of `problem` (0 for none).
double cost_of(ceres::Problem& problem, const std::vector<ceres::ResidualBlockId>& ids,
               int threads) {
  if (ids.empty()) return 0.0;
  ceres::Problem::EvaluateOptions eo;
  eo.residual_blocks = ids;
  eo.num_threads = threads;
  double c = 0;
  problem.Evaluate(eo, &c, nullptr, nullptr, nullptr);
  return c;
}

ceres::Solver::Options solver_options(int iterations, int threads) {
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  options.max_num_iterations = iterations;
  options.num_threads = threads;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.function_tolerance = 1e-5;
  return options;
}

}  // namespace

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

TermIds::TermIds(const std::vector<const char*>& names) {
  for (const char* name : names) terms_.push_back({name, {}});
}

std::vector<ceres::ResidualBlockId>& TermIds::operator[](const std::string& name) {
  for (auto& term : terms_)
    if (term.first == name) return term.second;
  throw std::logic_error("no term '" + name + "' in this problem");
}

std::vector<std::pair<std::string, size_t>> residual_counts(const ceres::Problem& problem,
                                                            const TermIds& ids) {
  std::vector<std::pair<std::string, size_t>> out;
  for (const auto& [name, blocks] : ids.terms()) {
    size_t n = 0;
    for (const ceres::ResidualBlockId id : blocks)
      n += problem.GetCostFunctionForResidualBlock(id)->num_residuals();
    out.push_back({name, n});
  }
  return out;
}

TermCosts term_costs(ceres::Problem& problem, const TermIds& ids, int threads) {
  TermCosts out;
  for (const auto& [name, blocks] : ids.terms()) {
    const double c = cost_of(problem, blocks, threads);
    out.cost.push_back({name, c});
    out.total += c;
  }
  return out;
}

void run_problem(ceres::Problem& problem, const TermIds& ids, int iterations, int threads,
                 Progress& progress, Clock::time_point t0, ProblemReport& rep) {
  ceres::Solver::Options options = solver_options(iterations, threads);
  const int units_before = progress.done_units;
  IterationCallback callback([&](const ceres::IterationSummary& it) {
    if (progress.cancelled()) return false;
    progress.done_units = units_before + std::min(it.iteration + 1, iterations + 1);
    if (progress.reporting()) {
      SolveProgress p;
      p.stage = "solve";
      p.pyramid = rep.pyramid;
      p.sweep = rep.sweep;
      p.level = rep.level;
      p.iteration = it.iteration;
      p.cost = it.cost;
      p.fraction = progress.solve_fraction(progress.done_units);
      progress.report(p);
    }
    return true;
  });
  options.callbacks.push_back(&callback);
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  progress.check_cancel();
  progress.done_units = units_before + iterations + 1;
  rep.final_costs = term_costs(problem, ids, threads);
  rep.iterations = static_cast<int>(summary.iterations.size()) - 1;
  rep.termination = ceres::TerminationTypeToString(summary.termination_type);
  rep.seconds = seconds_since(t0);
}

}  // namespace kagami

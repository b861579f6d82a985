// Progress and cancellation of a solve.
#include "solve/progress.hpp"

#include <algorithm>

#include "kagami/footage.hpp"

namespace kagami {

void Progress::check_cancel() const {
  if (cancelled()) throw Cancelled();
}

void Progress::report(const char* stage, int pyramid, int sweep, int level, int iteration,
                      double cost, double fraction) const {
  check_cancel();
  if (!options_.progress) return;
  SolveProgress p;
  p.stage = stage;
  p.pyramid = pyramid;
  p.sweep = sweep;
  p.level = level;
  p.iteration = iteration;
  p.cost = cost;
  p.fraction = fraction;
  options_.progress(p);
}

double Progress::solve_fraction(double units) const {
  return solve_start() + (0.99 - solve_start()) * units / std::max(1, total_units);
}

}  // namespace kagami

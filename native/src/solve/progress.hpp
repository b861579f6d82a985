// Progress and cancellation of a solve: where on the 0-1 bar each stage is, and the one place that
// asks the caller's cancel flag.
#pragma once

#include "kagami/solver.hpp"

namespace kagami {

class Progress {
 public:
  Progress(const SolveOptions& options, bool uses_flow)
      : options_(options), uses_flow_(uses_flow) {}

  bool cancelled() const { return options_.cancel && options_.cancel->load(); }
  const std::atomic<bool>* cancel_flag() const { return options_.cancel; }
  // Throws Cancelled when the caller asked to stop.
  void check_cancel() const;
  bool reporting() const { return static_cast<bool>(options_.progress); }
  void report(const SolveProgress& p) const { options_.progress(p); }
  // Checks for cancellation, then reports (when asked to).
  void report(const char* stage, int pyramid, int sweep, int level, int iteration, double cost,
              double fraction) const;
  // Where the level-by-level solve starts on the progress bar: after the footage (10 %) and, with
  // point tracks, their optical flow (about a third of a default solve).
  double solve_start() const { return uses_flow_ ? 0.35 : 0.1; }
  // The progress bar's position once `units` of the solve's total_units are done.
  double solve_fraction(double units) const;

  int total_units = 1;  // Levenberg-Marquardt iterations (+ 1 per problem) of the whole solve
  int done_units = 0;

 private:
  const SolveOptions& options_;
  bool uses_flow_;
};

}  // namespace kagami

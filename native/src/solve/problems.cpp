// The set-up and the end every problem of the solve shares.
#include "solve/problems.hpp"

#include <algorithm>

#include "solve/terms.hpp"

namespace kagami {

ProblemSetup::ProblemSetup(const SolveModel& m, SolveData& d, const std::vector<const char*>& terms)
    : t0(Clock::now()), ids(terms), point_weight(1.0 / std::max(1, m.settings.points_per_link)) {
  d.progress.check_cancel();
  compute_views(m, d);
}

void add_link_terms(const LinkProblem& t, TermIds& ids) {
  add_torque_term(t, ids["torque"]);
  add_depth_prior_term(t, ids["depth"]);
  add_pose_prior_term(t, ids["pose"]);
  add_norm_term(t, ids["norm"]);
}

void finish_problem(ProblemSetup& p, const SolveModel& m, SolveData& d, int iterations, bool fit,
                    ProblemReport& rep) {
  rep.residuals = residual_counts(p.problem, p.ids);
  rep.initial = term_costs(p.problem, p.ids, m.settings.threads);
  if (!fit) {
    // Nothing from the footage to refine against (image terms off): the priors alone would only
    // pull the motion away from what the level pass fitted.
    rep.final_costs = rep.initial;
    rep.iterations = 0;
    rep.termination = "skipped: no image terms";
    rep.seconds = seconds_since(p.t0);
    d.progress.done_units += iterations + 1;
    return;
  }
  run_problem(p.problem, p.ids, iterations, m.settings.threads, d.progress, p.t0, rep);
}

}  // namespace kagami

// Inverse dynamics speed: Kagami's rnea on the default 17-link body (double and ceres::Jet)
// against MuJoCo (mj_rne, and mj_inverse with the position/velocity stages it needs) on the
// same model, built from the Model as MJCF, in the same run.
#include <benchmark/benchmark.h>
#include <ceres/jet.h>
#include <mujoco/mujoco.h>
#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>

#include "kagami/body.hpp"
#include "kagami/dynamics.hpp"

using namespace kagami;

namespace {

struct State {
  Model model = default_body(1.75, 70.0);
  Eigen::VectorXd q, v, a;
  State() {
    std::mt19937 rng(7);
    std::normal_distribution<double> n(0, 1);
    q.resize(model.nq);
    v.resize(model.nv);
    a.resize(model.nv);
    for (const Link& link : model.links) {
      const int iq = link.idx_q + (link.joint == JointType::Free ? 3 : 0);
      if (link.joint == JointType::Free) q.head<3>() = Eigen::Vector3d(0.1, 0.2, 0.9);
      if (link.joint == JointType::Free || link.joint == JointType::Ball)
        q.segment<4>(iq) = Eigen::Vector4d(n(rng), n(rng), n(rng), n(rng)).normalized();
    }
    for (int k = 0; k < model.nv; ++k) v(k) = n(rng), a(k) = 5 * n(rng);
  }
};

const State& state() {
  static const State s;
  return s;
}

struct Mujoco {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  explicit Mujoco(const Model& model) {
    char path[] = "/tmp/kagami_bench_XXXXXX.xml";
    const int fd = mkstemps(path, 4);
    if (fd < 0) throw std::runtime_error("cannot create a temporary MJCF file");
    close(fd);
    std::ofstream(path) << model_to_mjcf(model);
    char error[1000] = "";
    m = mj_loadXML(path, nullptr, error, sizeof error);
    std::remove(path);
    if (!m) throw std::runtime_error(std::string("MuJoCo: ") + error);
    d = mj_makeData(m);
    // The default body is in depth-first order, so the coordinates coincide with MuJoCo's.
    const State& s = state();
    for (int k = 0; k < m->nq; ++k) d->qpos[k] = s.q(k);
    for (int k = 0; k < m->nv; ++k) d->qvel[k] = s.v(k), d->qacc[k] = s.a(k);
  }
  ~Mujoco() {
    mj_deleteData(d);
    mj_deleteModel(m);
  }
};

Mujoco& mujoco() {
  static Mujoco mj(state().model);
  return mj;
}

// What mj_rne needs from the position and velocity stages (cdof, cinert, cvel, cdof_dot), plus
// the recursion itself: the same work as one rnea call.
void mujoco_rne_with_kinematics(Mujoco& mj) {
  mj_kinematics(mj.m, mj.d);
  mj_comPos(mj.m, mj.d);
  mj_comVel(mj.m, mj.d);
  mj_rne(mj.m, mj.d, 1, mj.d->qfrc_inverse);
}

// Thread CPU time per call: the machine is shared, so wall time would count other processes.
double thread_ns() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e9 * t.tv_sec + t.tv_nsec;
}
template <class F>
double ns_per_call(F&& f, int calls) {
  for (int i = 0; i < calls / 10; ++i) f();
  const double t0 = thread_ns();
  for (int i = 0; i < calls; ++i) f();
  return (thread_ns() - t0) / calls;
}

void BM_KagamiRnea(benchmark::State& bench) {
  const State& s = state();
  DynamicsData data(s.model);
  for (auto _ : bench) {
    rnea(s.model, data, s.q, s.v, s.a);
    benchmark::DoNotOptimize(data.tau.data());
    benchmark::ClobberMemory();
  }
  // Speed-up against MuJoCo measured side by side, interleaved (best of 5 short runs each).
  Mujoco& mj = mujoco();
  double ours = 1e30, rne = 1e30, inverse = 1e30;
  for (int r = 0; r < 5; ++r) {
    ours = std::min(ours, ns_per_call(
                              [&] {
                                rnea(s.model, data, s.q, s.v, s.a);
                                benchmark::DoNotOptimize(data.tau.data());
                              },
                              20000));
    rne = std::min(rne, ns_per_call([&] { mujoco_rne_with_kinematics(mj); }, 20000));
    inverse = std::min(inverse, ns_per_call([&] { mj_inverse(mj.m, mj.d); }, 20000));
  }
  bench.counters["x_vs_mj_kin_rne"] = rne / ours;
  bench.counters["x_vs_mj_inverse"] = inverse / ours;
  static bool printed = false;
  if (!printed) {
    printed = true;
    std::printf(
        "# thread CPU time per call: rnea %.0f ns, MuJoCo kinematics+comPos+comVel+rne %.0f ns "
        "(%.2fx), mj_inverse %.0f ns (%.2fx)\n",
        ours, rne, rne / ours, inverse, inverse / ours);
  }
}
BENCHMARK(BM_KagamiRnea);

// mj_rne alone, its inputs (cdof, cinert, cvel, cdof_dot) computed once beforehand: a lower
// bound for MuJoCo, less work than one rnea call.
void BM_MujocoRneOnly(benchmark::State& bench) {
  Mujoco& mj = mujoco();
  mj_fwdPosition(mj.m, mj.d);
  mj_fwdVelocity(mj.m, mj.d);
  for (auto _ : bench) {
    mj_rne(mj.m, mj.d, 1, mj.d->qfrc_inverse);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_MujocoRneOnly);

void BM_MujocoKinematicsRne(benchmark::State& bench) {
  Mujoco& mj = mujoco();
  for (auto _ : bench) {
    mujoco_rne_with_kinematics(mj);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_MujocoKinematicsRne);

// mj_inverse: position stage (kinematics, com, mass matrix and its factorisation, ...),
// velocity stage, then the inverse dynamics.
void BM_MujocoInverse(benchmark::State& bench) {
  Mujoco& mj = mujoco();
  for (auto _ : bench) {
    mj_inverse(mj.m, mj.d);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_MujocoInverse);

// The state as Jets, as the solver runs the recursion inside Ceres: the first N coordinates of q
// and of v carry the derivative seeds.
template <int N>
struct JetState {
  using J = ceres::Jet<double, N>;
  VectorX<J> q, v, a;
  explicit JetState(const State& s) : q(s.q.cast<J>()), v(s.v.cast<J>()), a(s.a.cast<J>()) {
    for (int k = 0; k < N; ++k) {
      if (k < s.model.nv) v(k).v[k] = 1;
      if (k < s.model.nq) q(k).v[k] = 1;
    }
  }
};

template <int N>
void BM_KagamiRneaJet(benchmark::State& bench) {
  const State& s = state();
  DynamicsDataT<ceres::Jet<double, N>> data(s.model);
  const JetState<N> j(s);
  const auto &q = j.q, &v = j.v, &a = j.a;
  for (auto _ : bench) {
    rnea(s.model, data, q, v, a);
    benchmark::DoNotOptimize(data.tau.data());
    benchmark::ClobberMemory();
  }
}
// One link's torque at a time (rnea_link), averaged over the 17 links: what a per-link torque
// residual needs.
template <int N>
void BM_KagamiRneaLinkJet(benchmark::State& bench) {
  const State& s = state();
  DynamicsDataT<ceres::Jet<double, N>> data(s.model);
  const JetState<N> j(s);
  const auto &q = j.q, &v = j.v, &a = j.a;
  int link = 0;
  for (auto _ : bench) {
    rnea_link(s.model, data, q, v, a, link);
    link = (link + 1) % s.model.size();
    benchmark::DoNotOptimize(data.tau.data());
    benchmark::ClobberMemory();
  }
}
BENCHMARK_TEMPLATE(BM_KagamiRneaLinkJet, 16);

BENCHMARK_TEMPLATE(BM_KagamiRneaJet, 16);
BENCHMARK_TEMPLATE(BM_KagamiRneaJet, 32);

}  // namespace

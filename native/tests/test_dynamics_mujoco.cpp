// rnea against MuJoCo's mj_inverse (an independent implementation) on the same body, built as
// MJCF from the Model, for hundreds of random states (q, v, a).
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <random>
#include <string>

#include "kagami/body.hpp"
#include "kagami/dynamics.hpp"

using namespace kagami;

namespace {

// Loads an MJCF string through a temporary file; fails the test with MuJoCo's message.
mjModel* load_mujoco(const std::string& xml) {
  char path[] = "/tmp/kagami_mjcf_XXXXXX.xml";
  const int fd = mkstemps(path, 4);
  EXPECT_GE(fd, 0);
  if (fd < 0) return nullptr;
  close(fd);
  {
    std::ofstream out(path);
    out << xml;
  }
  char error[1000] = "";
  mjModel* m = mj_loadXML(path, nullptr, error, sizeof error);
  std::remove(path);
  EXPECT_NE(m, nullptr) << error << "\n" << xml;
  return m;
}

// A body with hinges, fixed joints, a tapered link, and links in breadth-first (not depth-first)
// order, so the dof layouts of Kagami and MuJoCo differ and must be matched by joint name.
Model hinge_fixed_body() {
  nlohmann::json body = body_to_json(default_body(1.8, 80.0));
  std::vector<nlohmann::json> links(body["links"].begin(), body["links"].end());
  for (auto& l : links) {
    const std::string n = l["name"];
    if (n == "shin_l" || n == "shin_r") l["dof"] = "hinge", l["axis"] = {1, 0, 0};
    if (n == "forearm_l") l["dof"] = "hinge", l["axis"] = {0.3, -1, 0.2};
    if (n == "hand_l" || n == "foot_r" || n == "neck") l["dof"] = "fixed";
    if (n == "thigh_l") {
      l.erase("radius");
      l.erase("mass");
      l["radii"] = {0.09, 0.05};
    }
  }
  // Breadth-first order: sort by depth, stable.
  Model depth = body_from_json(body);
  std::stable_sort(
      links.begin(), links.end(), [&](const nlohmann::json& a, const nlohmann::json& b) {
        return depth.links[depth.find(a["name"])].level < depth.links[depth.find(b["name"])].level;
      });
  nlohmann::json sorted = {{"links", links}};
  return body_from_json(sorted);
}

struct Comparison {
  double max_relative = 0;
  int states = 0;
};

// Random unit quaternion (uniform on S^3).
void random_quaternion(std::mt19937& rng, double* q) {
  std::normal_distribution<double> n(0, 1);
  double s = 0;
  for (int k = 0; k < 4; ++k) s += (q[k] = n(rng)) * q[k];
  for (int k = 0; k < 4; ++k) q[k] /= std::sqrt(s);
}

Comparison compare_with_mujoco(const Model& model, int states, unsigned seed) {
  Comparison result;
  mjModel* m = load_mujoco(model_to_mjcf(model));
  if (!m) return result;
  mjData* d = mj_makeData(m);
  EXPECT_EQ(m->nv, model.nv);
  EXPECT_EQ(m->nq, model.nq);
  // Index maps by joint name: Kagami coordinate -> MuJoCo coordinate.
  std::vector<int> qmap(model.nq), vmap(model.nv);
  for (const Link& link : model.links) {
    if (link.joint == JointType::Fixed) continue;
    const int j = mj_name2id(m, mjOBJ_JOINT, link.name.c_str());
    EXPECT_GE(j, 0) << link.name;
    const int nq = link.joint == JointType::Free ? 7 : link.joint == JointType::Ball ? 4 : 1;
    const int nv = link.joint == JointType::Free ? 6 : link.joint == JointType::Ball ? 3 : 1;
    for (int k = 0; k < nq; ++k) qmap[link.idx_q + k] = m->jnt_qposadr[j] + k;
    for (int k = 0; k < nv; ++k) vmap[link.idx_v + k] = m->jnt_dofadr[j] + k;
  }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  DynamicsData data(model);
  Eigen::VectorXd q(model.nq), v(model.nv), a(model.nv);
  for (int s = 0; s < states; ++s) {
    for (const Link& link : model.links) {
      const int iq = link.idx_q;
      switch (link.joint) {
        case JointType::Free:
          for (int k = 0; k < 3; ++k) q(iq + k) = 2 * u(rng);
          random_quaternion(rng, &q(iq + 3));
          break;
        case JointType::Ball:
          random_quaternion(rng, &q(iq));
          break;
        case JointType::Hinge:
          q(iq) = 3.1 * u(rng);
          break;
        case JointType::Fixed:
          break;
      }
    }
    for (int k = 0; k < model.nv; ++k) v(k) = 5 * u(rng), a(k) = 20 * u(rng);
    for (int k = 0; k < model.nq; ++k) d->qpos[qmap[k]] = q(k);
    for (int k = 0; k < model.nv; ++k) d->qvel[vmap[k]] = v(k), d->qacc[vmap[k]] = a(k);
    mj_inverse(m, d);
    rnea(model, data, q, v, a);
    double scale = 1, diff = 0;
    for (int k = 0; k < model.nv; ++k) {
      scale = std::max(scale, std::abs(d->qfrc_inverse[vmap[k]]));
      diff = std::max(diff, std::abs(data.tau(k) - d->qfrc_inverse[vmap[k]]));
    }
    result.max_relative = std::max(result.max_relative, diff / scale);
    ++result.states;
  }
  mj_deleteData(d);
  mj_deleteModel(m);
  return result;
}

}  // namespace

TEST(DynamicsMujoco, DefaultBodyMatchesMjInverse) {
  const Model model = default_body(1.75, 70.0);
  const Comparison c = compare_with_mujoco(model, 200, 1);
  EXPECT_EQ(c.states, 200);
  EXPECT_LT(c.max_relative, 1e-8);
  RecordProperty("max_relative_error", std::to_string(c.max_relative));
  std::printf("default body: max relative |tau - mj_inverse| over %d states: %.3g\n", c.states,
              c.max_relative);
}

TEST(DynamicsMujoco, HingeAndFixedJointsMatchMjInverse) {
  const Model model = hinge_fixed_body();
  ASSERT_EQ(model.links[2].name, "thigh_l");  // really breadth-first, not the default order
  const Comparison c = compare_with_mujoco(model, 200, 2);
  EXPECT_EQ(c.states, 200);
  EXPECT_LT(c.max_relative, 1e-8);
  std::printf("hinge/fixed body: max relative |tau - mj_inverse| over %d states: %.3g\n", c.states,
              c.max_relative);
}

TEST(DynamicsMujoco, ZeroGravityAndOtherGravityMatch) {
  Model model = default_body(1.6, 55.0);
  model.gravity = Eigen::Vector3d(0.5, -1.0, -3.7);
  const Comparison c = compare_with_mujoco(model, 100, 3);
  EXPECT_EQ(c.states, 100);
  EXPECT_LT(c.max_relative, 1e-8);
}

TEST(DynamicsMujoco, ComparisonCanFail) {
  // The oracle must notice a wrong model: perturb one inertia after building the MJCF.
  const Model model = default_body(1.75, 70.0);
  mjModel* m = load_mujoco(model_to_mjcf(model));
  ASSERT_NE(m, nullptr);
  Model wrong = model;
  wrong.links[6].mass *= 1.01;
  mjData* d = mj_makeData(m);
  DynamicsData data(wrong);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(model.nq), v = Eigen::VectorXd::Zero(model.nv),
                  a = Eigen::VectorXd::Zero(model.nv);
  for (const Link& link : model.links) q(link.idx_q + (link.joint == JointType::Free ? 3 : 0)) = 1;
  rnea(wrong, data, q, v, a);
  for (int k = 0; k < model.nq; ++k) d->qpos[k] = q(k);
  mj_inverse(m, d);
  double diff = 0;
  for (int k = 0; k < model.nv; ++k)
    diff = std::max(diff, std::abs(data.tau(k) - d->qfrc_inverse[k]));
  EXPECT_GT(diff, 1e-3);
  mj_deleteData(d);
  mj_deleteModel(m);
}

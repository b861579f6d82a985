// The body model as a MuJoCo MJCF document: the independent oracle for rnea (tests, benchmarks).
#include <cstdio>
#include <functional>
#include <sstream>

#include "kagami/dynamics.hpp"

namespace kagami {

namespace {

std::string num(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", x);
  return buffer;
}

std::string vec(const Eigen::Vector3d& v) { return num(v(0)) + " " + num(v(1)) + " " + num(v(2)); }

}  // namespace

std::string model_to_mjcf(const Model& model) {
  std::vector<std::vector<int>> children(model.links.size());
  int root = -1;
  for (int i = 0; i < model.size(); ++i) {
    if (model.links[i].parent < 0)
      root = i;
    else
      children[model.links[i].parent].push_back(i);
  }
  std::ostringstream x;
  x << "<mujoco model=\"kagami\">\n"
    << "  <compiler angle=\"radian\" inertiafromgeom=\"false\" boundmass=\"0\" "
       "boundinertia=\"0\"/>\n"
    << "  <option gravity=\"" << vec(model.gravity) << "\">\n"
    << "    <flag contact=\"disable\" constraint=\"disable\" passive=\"disable\"/>\n"
    << "  </option>\n"
    << "  <worldbody>\n";
  std::function<void(int, int)> emit = [&](int i, int depth) {
    const Link& link = model.links[i];
    const std::string pad(2 * depth + 4, ' ');
    x << pad << "<body name=\"" << link.name << "\" pos=\"" << vec(link.offset) << "\">\n";
    switch (link.joint) {
      case JointType::Free:
        x << pad << "  <freejoint name=\"" << link.name << "\"/>\n";
        break;
      case JointType::Ball:
        x << pad << "  <joint name=\"" << link.name << "\" type=\"ball\"/>\n";
        break;
      case JointType::Hinge:
        x << pad << "  <joint name=\"" << link.name << "\" type=\"hinge\" axis=\"" << vec(link.axis)
          << "\"/>\n";
        break;
      case JointType::Fixed:
        break;
    }
    const Eigen::Matrix3d& I = link.inertia;
    x << pad << "  <inertial pos=\"" << vec(link.com) << "\" mass=\"" << num(link.mass)
      << "\" fullinertia=\"" << num(I(0, 0)) << " " << num(I(1, 1)) << " " << num(I(2, 2)) << " "
      << num(I(0, 1)) << " " << num(I(0, 2)) << " " << num(I(1, 2)) << "\"/>\n";
    for (int c : children[i]) emit(c, depth + 1);
    x << pad << "</body>\n";
  };
  if (root >= 0) emit(root, 0);
  x << "  </worldbody>\n</mujoco>\n";
  return x.str();
}

}  // namespace kagami

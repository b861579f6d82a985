// Building the solve's fixed description once: spline, points, levels, torque bodies, floor ends.
#include "solve/model.hpp"

#include <algorithm>
#include <limits>

namespace kagami {

namespace {

std::vector<TorqueModel> torque_models_of(const Model& body) {
  std::vector<TorqueModel> out;
  for (int l = 0; l < body.size(); ++l) {
    TorqueModel tm;
    std::vector<int> index(body.size(), -1);
    const bool root = body.links[l].parent < 0;
    const std::vector<int>& above = body.supports[l];
    for (int i = 0; i < body.size(); ++i) {
      const bool ancestor = std::binary_search(above.begin(), above.end(), i);
      if (!root && !ancestor && !body.in_subtree(i, l)) continue;
      Link link = body.links[i];
      link.parent = link.parent < 0 ? -1 : index[link.parent];
      index[i] = static_cast<int>(tm.links.size());
      tm.links.push_back(i);
      tm.model.links.push_back(link);
    }
    tm.model.gravity = root ? Eigen::Vector3d::Zero() : body.gravity;
    finalize_model(tm.model);
    tm.link = index[l];
    out.push_back(std::move(tm));
  }
  return out;
}

// The leaf links that touch the floor at some keyframe (their joint or tip within 5 cm of the
// lowest joint or tip of all keyframe poses), each end held at the lowest height it reaches at the
// keys. With the shot's floor the same ends are held at the same clearance above the floor (an
// ankle stays its keyed height above a planted heel) but on the artist's floor: the keys' own
// floor, where the lowest end's cylinder touches, is moved onto it.
std::vector<FloorEnd> floor_ends_of(const SolveModel& m) {
  const Model& body = m.body;
  double floor = std::numeric_limits<double>::infinity();
  double keyed_floor = std::numeric_limits<double>::infinity();  // the lowest cylinder surface
  for (int key : m.key_frames) {
    const Kinematics& kin = m.initial_kin[key - m.begin];
    for (int l = 0; l < body.size(); ++l) {
      floor = std::min({floor, kin.joint[l].z(), kin.tip[l].z()});
      if (body.leaf[l])
        keyed_floor = std::min({keyed_floor, kin.joint[l].z() - body.links[l].radius_joint,
                                kin.tip[l].z() - body.links[l].radius_tip});
    }
  }
  const double lift = m.shot.has_floor && std::isfinite(keyed_floor) ? m.shot.floor_z - keyed_floor : 0.0;
  std::vector<FloorEnd> out;
  for (int l = 0; l < body.size(); ++l) {
    if (!body.leaf[l]) continue;
    std::array<double, 2> low = {std::numeric_limits<double>::infinity(),
                                 std::numeric_limits<double>::infinity()};
    for (int key : m.key_frames) {
      const Kinematics& kin = m.initial_kin[key - m.begin];
      low[0] = std::min(low[0], kin.joint[l].z());
      low[1] = std::min(low[1], kin.tip[l].z());
    }
    if (std::min(low[0], low[1]) < floor + 0.05) out.push_back({l, {low[0] + lift, low[1] + lift}});
  }
  return out;
}

// Per link: which links the pyramid and the floor single out (floor ends, what carries one, the
// trunk).
void classify_links(SolveModel& m) {
  const Model& body = m.body;
  m.on_floor.assign(body.size(), 0);
  m.carries_floor_end.assign(body.size(), 0);
  m.trunk.assign(body.size(), 0);
  for (const FloorEnd& e : m.floor_ends) {
    m.on_floor[e.link] = 1;
    for (int a : body.supports[e.link]) m.carries_floor_end[a] = 1;
  }
  for (int l = 0; l < body.size(); ++l) {
    int leaves = 0;
    for (int d : body.subtrees[l]) leaves += body.leaf[d];
    m.trunk[l] = leaves >= 2;
  }
}

}  // namespace

bool SolveModel::is_key(int f) const {
  return std::binary_search(key_frames.begin(), key_frames.end(), f);
}

int SolveModel::track_level() const {
  int level = settings.track_pyramid;
  while (settings.track_max_width > 0 && level < 5 &&
         (shot.camera.width >> level) > settings.track_max_width)
    ++level;
  return level;
}

int SolveModel::pull_level() const {
  int level = 0;
  while ((shot.camera.width >> level) > 500) ++level;
  return level;
}

int SolveModel::colour_level() const {
  int level = -1;
  if (settings.silhouette > 0) level = *std::min_element(pyramid.begin(), pyramid.end());
  if (settings.background_pull > 0)
    level = level < 0 ? pull_level() : std::min(level, pull_level());
  return level;
}

std::vector<int> SolveModel::frames_between_keys() const {
  std::vector<int> out;
  for (int f = std::max(begin, key_frames.front()); f <= std::min(end, key_frames.back()); ++f)
    if (!is_key(f)) out.push_back(f);
  return out;
}

std::vector<std::pair<int, int>> SolveModel::carried_points(int l) const {
  std::vector<std::pair<int, int>> own, others;
  for (int i = 0; i < static_cast<int>(points[l].size()); ++i) own.push_back({l, i});
  if (settings.subtree_points) {
    for (int d : body.subtrees[l]) {
      if (d == l) continue;
      for (int i = 0; i < static_cast<int>(points[d].size()); ++i) others.push_back({d, i});
    }
  }
  const size_t budget = static_cast<size_t>(settings.carried_points);
  if (others.size() > budget) {
    std::vector<std::pair<int, int>> thinned;
    for (size_t j = 0; j < budget; ++j) thinned.push_back(others[j * others.size() / budget]);
    others.swap(thinned);
  }
  own.insert(own.end(), others.begin(), others.end());
  return own;
}

std::vector<std::pair<int, double>> SolveModel::anchors_of(int f) const {
  std::vector<std::pair<int, double>> out;
  const auto it = std::lower_bound(key_frames.begin(), key_frames.end(), f);
  if (it != key_frames.end() && *it == f) return out;  // a keyframe anchors itself exactly
  const int next = it != key_frames.end() ? *it : -1;
  const int prev = it != key_frames.begin() ? *(it - 1) : -1;
  if (settings.anchor_keys == 1) {
    if (prev >= 0 && (next < 0 || f - prev <= next - f)) {
      out.push_back({prev, 1.0});
    } else if (next >= 0) {
      out.push_back({next, 1.0});
    }
    return out;
  }
  const double gap = (prev >= 0 && next >= 0) ? double(next - prev)
                     : prev >= 0              ? double(end - prev + 1)
                                              : double(next - begin + 1);
  if (prev >= 0) out.push_back({prev, 1.0 - (f - prev) / gap});
  if (next >= 0) out.push_back({next, 1.0 - (next - f) / gap});
  return out;
}

SolveModel make_solve_model(const Shot& shot, const SolverSettings& settings) {
  SolveModel m(shot, settings);
  const Model& body = shot.body;
  m.begin = shot.frame_begin;
  m.end = shot.frame_end;
  for (const Keyframe& k : shot.keyframes) m.key_frames.push_back(k.frame);
  m.keyframe_spline = make_keyframe_spline(body, shot.keyframes, settings.tangents);
  m.initial = solver_spline(shot, settings, m.keyframe_spline);
  m.initial_kin.resize(m.frames());
  for (int f = m.begin; f <= m.end; ++f)
    forward_kinematics(body, m.initial.pose(body, f), m.initial_kin[f - m.begin]);
  m.points = link_surface_points(body, settings.points_per_link);
  m.point_offset.assign(body.size() + 1, 0);
  for (int l = 0; l < body.size(); ++l)
    m.point_offset[l + 1] = m.point_offset[l] + static_cast<int>(m.points[l].size());
  for (int l = 0; l < body.size(); ++l) m.torque_scales.push_back(torque_scale(body, l));
  m.torque_models = torque_models_of(body);
  m.levels.assign(body.max_level() + 1, {});
  for (int l = 0; l < body.size(); ++l) {
    if (body.links[l].joint != JointType::Fixed) m.levels[body.links[l].level].push_back(l);
  }
  // Pyramid levels, none coarser than min_pyramid_width.
  for (int level : settings.pyramid) {
    while (level > 0 && (shot.camera.width >> level) < settings.min_pyramid_width) --level;
    if (m.pyramid.empty() || m.pyramid.back() != level) m.pyramid.push_back(level);
  }
  m.floor_ends = floor_ends_of(m);
  classify_links(m);
  return m;
}

Pose reduced_pose(const TorqueModel& tm, const Pose& pose) {
  Pose p;
  p.root_position = pose.root_position;
  for (int i : tm.links) p.rotations.push_back(pose.rotations[i]);
  return p;
}

}  // namespace kagami

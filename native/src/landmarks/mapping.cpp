// BlazePose's landmark names and their counterparts among the body's links.
#include "kagami/landmarks.hpp"

namespace kagami {

const std::array<const char*, kLandmarkCount>& landmark_names() {
  static const std::array<const char*, kLandmarkCount> names = {
      "nose",           "left_eye_inner",  "left_eye",        "left_eye_outer",
      "right_eye_inner", "right_eye",      "right_eye_outer", "left_ear",
      "right_ear",      "mouth_left",      "mouth_right",     "left_shoulder",
      "right_shoulder", "left_elbow",      "right_elbow",     "left_wrist",
      "right_wrist",    "left_pinky",      "right_pinky",     "left_index",
      "right_index",    "left_thumb",      "right_thumb",     "left_hip",
      "right_hip",      "left_knee",       "right_knee",      "left_ankle",
      "right_ankle",    "left_heel",       "right_heel",      "left_foot_index",
      "right_foot_index"};
  return names;
}

const char* crop_source_name(CropSource source) {
  switch (source) {
    case CropSource::Keys:
      return "keys";
    case CropSource::Previous:
      return "previous";
    case CropSource::Detector:
      return "detector";
    case CropSource::None:
      break;
  }
  return "none";
}

std::vector<LandmarkJoint> landmark_joints(const Model& model) {
  // BlazePose's left is the person's, as the body's "_l" (docs/dynamics.md: left side at +X).
  struct Pair {
    int landmark;
    const char* link;
    bool tip;
  };
  static const Pair pairs[] = {
      {11, "upperarm_l", false}, {12, "upperarm_r", false}, {13, "forearm_l", false},
      {14, "forearm_r", false},  {15, "hand_l", false},     {16, "hand_r", false},
      {23, "thigh_l", false},    {24, "thigh_r", false},    {25, "shin_l", false},
      {26, "shin_r", false},     {27, "foot_l", false},     {28, "foot_r", false},
      {31, "foot_l", true},      {32, "foot_r", true}};
  std::vector<LandmarkJoint> out;
  for (const Pair& p : pairs) {
    const int link = model.find(p.link);
    if (link >= 0) out.push_back({p.landmark, link, p.tip});
  }
  return out;
}

}  // namespace kagami

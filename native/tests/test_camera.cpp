// The shot camera: contract projection and the validation messages of camera_from_json.
#include <gtest/gtest.h>

#include "kagami/camera.hpp"

using kagami::Camera;
using kagami::CameraError;

namespace {

nlohmann::json example_camera() {
  return nlohmann::json::parse(R"({"width": 640, "height": 480, "fx": 800, "fy": 800,
      "cx": 319.5, "cy": 239.5,
      "world_to_camera": [[1,0,0,0],[0,0,-1,1.2],[0,1,0,5],[0,0,0,1]]})");
}

std::string error_of(const nlohmann::json& j) {
  try {
    kagami::camera_from_json(j, "shot.json: camera");
  } catch (const CameraError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Camera, ProjectsLikeTheContract) {
  const Camera cam = kagami::camera_from_json(example_camera(), "camera");
  // The DESIGN.md camera sits at y = -5, z = 1.2 looking along +Y.
  EXPECT_TRUE(cam.position().isApprox(Eigen::Vector3d(0, -5, 1.2)));
  double u, v, depth;
  ASSERT_TRUE(cam.project<double>(Eigen::Vector3d(0, 0, 1.2), &u, &v, &depth));
  EXPECT_DOUBLE_EQ(u, 319.5);
  EXPECT_DOUBLE_EQ(v, 239.5);
  EXPECT_DOUBLE_EQ(depth, 5.0);
  // Up in the world is up in the image (smaller v); +X is to the right.
  ASSERT_TRUE(cam.project<double>(Eigen::Vector3d(0.5, 0, 2.2), &u, &v));
  EXPECT_DOUBLE_EQ(u, 319.5 + 800 * 0.5 / 5);
  EXPECT_DOUBLE_EQ(v, 239.5 - 800 * 1.0 / 5);
  EXPECT_FALSE(cam.project<double>(Eigen::Vector3d(0, -6, 1.2), &u, &v));
  EXPECT_TRUE(cam.in_image(-0.5, 479.5));
  EXPECT_FALSE(cam.in_image(640.0, 10));
}

TEST(Camera, RoundTripsThroughJson) {
  const Camera cam = kagami::camera_from_json(example_camera(), "camera");
  const Camera again = kagami::camera_from_json(kagami::camera_to_json(cam), "camera");
  EXPECT_EQ(again.width, 640);
  EXPECT_TRUE(again.world_to_camera.isApprox(cam.world_to_camera));
}

TEST(Camera, NamesWhatIsWrong) {
  auto j = example_camera();
  j["fx"] = 0;
  EXPECT_EQ(error_of(j), "shot.json: camera.fx: focal length must be positive");
  j = example_camera();
  j["fy"] = -3;
  EXPECT_EQ(error_of(j), "shot.json: camera.fy: focal length must be positive");
  j = example_camera();
  j.erase("cx");
  EXPECT_EQ(error_of(j), "shot.json: camera.cx: missing");
  j = example_camera();
  j["width"] = 10.5;
  EXPECT_EQ(error_of(j), "shot.json: camera.width: must be a positive whole number of pixels");
  j = example_camera();
  j["focal"] = 1;
  EXPECT_EQ(error_of(j), "shot.json: camera.focal: unknown field");
  j = example_camera();
  j["world_to_camera"][0][0] = 2;
  EXPECT_NE(error_of(j).find("camera.world_to_camera: the 3x3 part must be a rotation"),
            std::string::npos);
  j = example_camera();
  j["world_to_camera"][3][3] = 2;
  EXPECT_EQ(error_of(j), "shot.json: camera.world_to_camera: the last row must be [0, 0, 0, 1]");
  j = example_camera();
  j["world_to_camera"].erase(1);
  EXPECT_EQ(error_of(j), "shot.json: camera.world_to_camera: must be 4 rows of 4 numbers");
}

// The shot file (kagami-shot/1): footage, camera, body, artist keyframes and solver settings,
// read and validated with one-line errors naming the file, the field and what is wrong.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/pose.hpp"
#include "kagami/settings.hpp"
#include "kagami/spline.hpp"

namespace kagami {

struct Shot {
  std::string path;                    // the shot file as given
  std::string footage_path;            // resolved against the shot file's folder
  int first_frame = 1;                 // frame number of the footage's first image
  int frame_begin = 1, frame_end = 1;  // inclusive range to solve
  double fps = 30;
  Camera camera;
  Model body;
  std::vector<Keyframe> keyframes;  // sorted by frame, at least two, inside the range
  nlohmann::json solver_block = nlohmann::json::object();  // the file's "solver" object, checked
                                                           // by resolve_settings when read
  // Optional (docs/formats.md): the number of images the frame numbers were made for (0: not
  // given; the solve checks that the footage decodes to it), the original of footage that is a
  // constant-rate copy (resolved; empty: none) and how the copy was made.
  int footage_frames = 0;
  std::string footage_source;
  nlohmann::json conformed;  // null, or {"rate", "frames", "method"}
  // Optional: the floor, a horizontal plane at this height (world z, m), as the artist placed it
  // over the footage. Without it the solve takes the floor from the lowest keyed joints.
  bool has_floor = false;
  double floor_z = 0;
};

// Reads and validates a shot file; throws ShotError with one line "FILE: FIELD: what is wrong".
Shot load_shot(const std::string& path);
// The same from a parsed document; `path` names it in messages and anchors relative paths.
Shot shot_from_json(const nlohmann::json& document, const std::string& path);
// The settings a solve uses: `mode` (empty: the block's own or "default") as the preset, then the
// shot's solver block, then `overrides` (the same keys, e.g. from Python).
SolverSettings resolve_settings(const Shot& shot, const std::string& mode,
                                const nlohmann::json& overrides = nlohmann::json::object());
// The shot as a kagami-shot/1 document (paths as resolved), e.g. to write a re-keyed copy.
nlohmann::json shot_to_json(const Shot& shot);

}  // namespace kagami

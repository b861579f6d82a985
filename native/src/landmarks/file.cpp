// The kagami-landmarks/1 file: writing, validating reading, and whether a file still fits a
// shot (its footage, range and models), with one line per problem.
#include <sys/stat.h>

#include <cmath>
#include <filesystem>

#include "blazepose.hpp"
#include "kagami/footage.hpp"
#include "kagami/motion.hpp"

namespace kagami {

namespace {

using nlohmann::json;

const char* const kFormat = "kagami-landmarks/1";

[[noreturn]] void fail(const std::string& where, const std::string& field,
                       const std::string& what) {
  throw LandmarksError(where + ": " + field + ": " + what);
}

// Rounded to `scale`ths (a power of ten): dividing last keeps the decimal's shortest form.
double rounded(double x, double scale) { return std::round(x * scale) / scale; }

double number(const json& j, const std::string& where, const std::string& field) {
  if (!j.is_number()) fail(where, field, "must be a number, got " + j.dump());
  return j.get<double>();
}

std::int64_t integer(const json& j, const std::string& where, const std::string& field) {
  if (!j.is_number_integer()) fail(where, field, "must be an integer, got " + j.dump());
  return j.get<std::int64_t>();
}

const json& member(const json& j, const char* key, const std::string& where,
                   const std::string& field) {
  if (!j.is_object()) fail(where, field, "must be an object, got " + j.dump());
  if (!j.contains(key)) fail(where, field + "." + key, "is missing");
  return j.at(key);
}

// An array of `n` arrays of `width` numbers each.
std::vector<std::vector<double>> rows(const json& j, size_t n, size_t width,
                                      const std::string& where, const std::string& field) {
  if (!j.is_array() || j.size() != n) {
    fail(where, field, "must be an array of " + std::to_string(n) + " entries");
  }
  std::vector<std::vector<double>> out(n, std::vector<double>(width));
  for (size_t i = 0; i < n; ++i) {
    const std::string f = field + "[" + std::to_string(i) + "]";
    if (!j[i].is_array() || j[i].size() != width) {
      fail(where, f, "must be an array of " + std::to_string(width) + " numbers, got " +
                         j[i].dump());
    }
    for (size_t k = 0; k < width; ++k) out[i][k] = number(j[i][k], where, f);
  }
  return out;
}

json identity_json(const ModelIdentity& m) {
  return {{"file", m.file}, {"bytes", m.bytes}, {"sha256", m.sha256}};
}

ModelIdentity model_from_json(const json& j, const std::string& where, const std::string& field) {
  ModelIdentity m;
  const json& file = member(j, "file", where, field);
  if (!file.is_string()) fail(where, field + ".file", "must be a string");
  m.file = file.get<std::string>();
  m.bytes = integer(member(j, "bytes", where, field), where, field + ".bytes");
  const json& sha = member(j, "sha256", where, field);
  if (!sha.is_string()) fail(where, field + ".sha256", "must be a string");
  m.sha256 = sha.get<std::string>();
  return m;
}

json frame_json(const LandmarkFrame& f) {
  json j = {{"frame", f.frame},
            {"score", rounded(f.score, 1e4)},
            {"source", crop_source_name(f.source)}};
  if (f.points.empty()) return j;
  j["crop"] = {{"centre", {rounded(f.crop.centre.x(), 1e3), rounded(f.crop.centre.y(), 1e3)}},
               {"size", rounded(f.crop.size, 1e3)},
               {"rotation", rounded(f.crop.rotation, 1e5)}};
  json points = json::array(), world = json::array();
  for (const Landmark& l : f.points) {
    points.push_back({rounded(l.image.x(), 1e3), rounded(l.image.y(), 1e3),
                      rounded(l.image.z(), 1e3), rounded(l.visibility, 1e4),
                      rounded(l.presence, 1e4)});
    world.push_back(
        {rounded(l.world.x(), 1e4), rounded(l.world.y(), 1e4), rounded(l.world.z(), 1e4)});
  }
  j["points"] = std::move(points);
  j["world"] = std::move(world);
  return j;
}

CropSource source_from_json(const json& j, const std::string& where, const std::string& field) {
  for (CropSource s :
       {CropSource::Keys, CropSource::Previous, CropSource::Detector, CropSource::None}) {
    if (j == crop_source_name(s)) return s;
  }
  fail(where, field, "must be \"keys\", \"previous\", \"detector\" or \"none\", got " + j.dump());
}

LandmarkFrame frame_from_json(const json& j, const std::string& where, const std::string& field) {
  LandmarkFrame f;
  f.frame = static_cast<int>(integer(member(j, "frame", where, field), where, field + ".frame"));
  f.score = number(member(j, "score", where, field), where, field + ".score");
  if (f.score < 0 || f.score > 1) fail(where, field + ".score", "must be within 0-1");
  f.source = source_from_json(member(j, "source", where, field), where, field + ".source");
  if (f.source == CropSource::None) {
    if (j.contains("points")) fail(where, field + ".points", "a frame of source none has none");
    return f;
  }
  const json& crop = member(j, "crop", where, field);
  const json& centre = member(crop, "centre", where, field + ".crop");
  if (!centre.is_array() || centre.size() != 2) {
    fail(where, field + ".crop.centre", "must be [x, y], got " + centre.dump());
  }
  f.crop.centre = {number(centre[0], where, field + ".crop.centre[0]"),
                   number(centre[1], where, field + ".crop.centre[1]")};
  f.crop.size = number(member(crop, "size", where, field + ".crop"), where, field + ".crop.size");
  if (!(f.crop.size > 0)) fail(where, field + ".crop.size", "must be > 0");
  f.crop.rotation =
      number(member(crop, "rotation", where, field + ".crop"), where, field + ".crop.rotation");
  const auto points =
      rows(member(j, "points", where, field), kLandmarkCount, 5, where, field + ".points");
  const auto world =
      rows(member(j, "world", where, field), kLandmarkCount, 3, where, field + ".world");
  f.points.resize(kLandmarkCount);
  for (int i = 0; i < kLandmarkCount; ++i) {
    Landmark& l = f.points[i];
    l.image = {points[i][0], points[i][1], points[i][2]};
    l.visibility = points[i][3];
    l.presence = points[i][4];
    l.world = {world[i][0], world[i][1], world[i][2]};
  }
  return f;
}

FootageIdentity footage_from_json(const json& j, const std::string& where) {
  FootageIdentity id;
  const json& path = member(j, "path", where, "footage");
  if (!path.is_string()) fail(where, "footage.path", "must be a string");
  id.path = path.get<std::string>();
  id.bytes = integer(member(j, "bytes", where, "footage"), where, "footage.bytes");
  id.mtime_ns = integer(member(j, "mtime_ns", where, "footage"), where, "footage.mtime_ns");
  id.width = static_cast<int>(integer(member(j, "width", where, "footage"), where, "footage.width"));
  id.height =
      static_cast<int>(integer(member(j, "height", where, "footage"), where, "footage.height"));
  return id;
}

std::string describe(const FootageIdentity& f) {
  return std::to_string(f.bytes) + " bytes, modified " + std::to_string(f.mtime_ns / 1000000000) +
         " s after 1970";
}

std::string describe(const ModelIdentity& m) {
  return m.file + " (" + std::to_string(m.bytes) + " bytes, sha256 " + m.sha256 + ")";
}

bool same_model(const ModelIdentity& a, const ModelIdentity& b) {
  return a.file == b.file && a.bytes == b.bytes && a.sha256 == b.sha256;
}

}  // namespace

const LandmarkFrame* Landmarks::find(int frame) const {
  if (frame < frame_begin || frame > frame_end) return nullptr;
  const size_t i = static_cast<size_t>(frame - frame_begin);
  return i < frames.size() ? &frames[i] : nullptr;
}

json landmarks_to_json(const Landmarks& l) {
  json frames = json::array();
  for (const LandmarkFrame& f : l.frames) frames.push_back(frame_json(f));
  json names = json::array();
  for (const char* name : landmark_names()) names.push_back(name);
  return {{"format", kFormat},
          {"footage",
           {{"path", l.footage.path},
            {"bytes", l.footage.bytes},
            {"mtime_ns", l.footage.mtime_ns},
            {"width", l.footage.width},
            {"height", l.footage.height}}},
          {"range", {l.frame_begin, l.frame_end}},
          {"model", identity_json(l.model)},
          {"detector", identity_json(l.detector)},
          {"landmarks", names},
          {"frames", frames},
          {"report", l.report}};
}

Landmarks landmarks_from_json(const json& doc, const std::string& where) {
  if (!doc.is_object()) throw LandmarksError(where + ": not a kagami-landmarks/1 object");
  const json& format = member(doc, "format", where, "document");
  if (format != kFormat) {
    fail(where, "format", format.dump() + " is not \"" + kFormat + "\" (another version?)");
  }
  Landmarks l;
  l.footage = footage_from_json(member(doc, "footage", where, "document"), where);
  const json& range = member(doc, "range", where, "document");
  if (!range.is_array() || range.size() != 2) fail(where, "range", "must be [first, last]");
  l.frame_begin = static_cast<int>(integer(range[0], where, "range[0]"));
  l.frame_end = static_cast<int>(integer(range[1], where, "range[1]"));
  if (l.frame_end < l.frame_begin) fail(where, "range", "last is before first");
  l.model = model_from_json(member(doc, "model", where, "document"), where, "model");
  l.detector = model_from_json(member(doc, "detector", where, "document"), where, "detector");
  const json& names = member(doc, "landmarks", where, "document");
  json expected = json::array();
  for (const char* name : landmark_names()) expected.push_back(name);
  if (names != expected) fail(where, "landmarks", "not BlazePose's 33 landmark names in order");
  const json& frames = member(doc, "frames", where, "document");
  const size_t count = static_cast<size_t>(l.frame_end - l.frame_begin + 1);
  if (!frames.is_array() || frames.size() != count) {
    fail(where, "frames", "must hold one entry per frame of the range (" + std::to_string(count) +
                              ")");
  }
  for (size_t i = 0; i < count; ++i) {
    const std::string field = "frames[" + std::to_string(i) + "]";
    l.frames.push_back(frame_from_json(frames[i], where, field));
    if (l.frames.back().frame != l.frame_begin + static_cast<int>(i)) {
      fail(where, field + ".frame", "must be " + std::to_string(l.frame_begin + i));
    }
  }
  if (doc.contains("report")) l.report = doc["report"];
  return l;
}

void write_landmarks(const std::string& path, const Landmarks& landmarks) {
  try {
    write_json_atomically(path, landmarks_to_json(landmarks));
  } catch (const MotionError& e) {
    throw LandmarksError(e.what());
  }
}

Landmarks read_landmarks(const std::string& path) {
  json doc;
  try {
    doc = read_json_file(path);
  } catch (const MotionError& e) {
    throw LandmarksError(e.what());
  }
  return landmarks_from_json(doc, path);
}

FootageIdentity footage_identity(const Shot& shot) {
  namespace fs = std::filesystem;
  FootageIdentity id;
  id.path = fs::weakly_canonical(fs::absolute(shot.footage_path)).string();
  const FootageInfo info = probe_footage(shot.footage_path, shot.first_frame, shot.path);
  id.width = info.width;
  id.height = info.height;
  const std::vector<std::string> files =
      is_image_sequence(shot.footage_path)
          ? sequence_files(shot.footage_path, shot.first_frame, shot.frame_begin, shot.frame_end)
          : std::vector<std::string>{shot.footage_path};
  for (const std::string& file : files) {
    struct stat st;
    if (::stat(file.c_str(), &st) != 0) throw FootageError(file + ": cannot be read");
    id.bytes += st.st_size;
    const std::int64_t mtime = std::int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
    id.mtime_ns = std::max(id.mtime_ns, mtime);
  }
  return id;
}

ModelIdentity model_identity(const std::string& path) {
  ModelIdentity m;
  m.file = std::filesystem::path(path).filename().string();
  struct stat st;
  const std::string sha = blazepose::sha256_file(path);
  if (::stat(path.c_str(), &st) != 0 || sha.empty()) {
    throw LandmarksError(path + ": the model file cannot be read");
  }
  m.bytes = st.st_size;
  m.sha256 = sha.substr(0, 16);
  return m;
}

std::vector<std::string> landmarks_staleness(const Landmarks& l, const Shot& shot,
                                             const LandmarkModels& models,
                                             const std::string& where) {
  std::vector<std::string> problems;
  const FootageIdentity now = footage_identity(shot);
  if (l.footage.path != now.path) {
    problems.push_back(where + ": made from the footage '" + l.footage.path +
                       "', the shot's is '" + now.path + "'");
  } else if (l.footage.bytes != now.bytes || l.footage.mtime_ns != now.mtime_ns) {
    problems.push_back(where + ": the footage '" + now.path + "' changed since (then " +
                       describe(l.footage) + ", now " + describe(now) + ")");
  }
  if (l.footage.width != now.width || l.footage.height != now.height) {
    problems.push_back(where + ": made from " + std::to_string(l.footage.width) + "x" +
                       std::to_string(l.footage.height) + " frames, the footage's are " +
                       std::to_string(now.width) + "x" + std::to_string(now.height));
  }
  if (l.frame_begin != shot.frame_begin || l.frame_end != shot.frame_end) {
    problems.push_back(where + ": covers frames [" + std::to_string(l.frame_begin) + ", " +
                       std::to_string(l.frame_end) + "], the shot's range is [" +
                       std::to_string(shot.frame_begin) + ", " + std::to_string(shot.frame_end) +
                       "]");
  }
  const ModelIdentity model = model_identity(models.landmark);
  if (!same_model(l.model, model)) {
    problems.push_back(where + ": made with the model " + describe(l.model) + ", now " +
                       describe(model));
  }
  const ModelIdentity detector = model_identity(models.detector);
  if (!same_model(l.detector, detector)) {
    problems.push_back(where + ": made with the detector " + describe(l.detector) + ", now " +
                       describe(detector));
  }
  return problems;
}

Landmarks read_fresh_landmarks(const std::string& path, const Shot& shot,
                               const LandmarkModels& models) {
  Landmarks l = read_landmarks(path);
  const std::vector<std::string> problems = landmarks_staleness(l, shot, models, path);
  if (!problems.empty()) throw LandmarksError(problems.front());
  return l;
}

}  // namespace kagami

// Checks on the files footage is made of, shared by the footage reader and the shot's checks.
#pragma once

#include <opencv2/videoio.hpp>
#include <string>

namespace kagami {

// Why `path` cannot be a video or an image of a sequence ("does not exist", "is a folder, not a
// file", "cannot be read (Permission denied)", "is empty (0 bytes)"), or "" when it is a
// readable, non-empty file (which may still fail to decode).
std::string footage_file_problem(const std::string& path);

// The file of shot frame `frame` of an image sequence whose image 0 is frame `first_frame`
// (numbered as probe_footage finds it); "" when no image of the sequence exists.
std::string sequence_frame_file(const std::string& pattern, int first_frame, int frame);

// Opens a video through OpenCV's FFmpeg backend with FFmpeg's own stderr diagnostics silenced
// (the caller reports one clear line); check isOpened().
cv::VideoCapture open_video(const std::string& path);

// The number of image 0 of a sequence pattern: the file numbered first_frame when it exists,
// else the lowest of 0..9 that exists; -1 when there is none.
int sequence_start(const std::string& pattern, int first_frame);

}  // namespace kagami

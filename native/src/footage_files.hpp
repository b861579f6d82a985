// Checks on the files footage is made of, shared by the footage reader and the shot's checks.
#pragma once

#include <string>

namespace kagami {

// Why `path` cannot be a video or an image of a sequence ("does not exist", "is a folder, not a
// file", "cannot be read (Permission denied)", "is empty (0 bytes)"), or "" when it is a
// readable, non-empty file (which may still fail to decode).
std::string footage_file_problem(const std::string& path);

// The file of shot frame `frame` of an image sequence whose image 0 is frame `first_frame`
// (numbered as probe_footage finds it); "" when no image of the sequence exists.
std::string sequence_frame_file(const std::string& pattern, int first_frame, int frame);

}  // namespace kagami

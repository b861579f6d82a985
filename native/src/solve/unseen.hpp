// Where a solve is blind: links in view between two keys (at the solve's pose) but hidden at
// both (at the artist's poses). Point tracks start only at keys, so nothing of the footage reaches
// such a link there but the frame-to-frame flow at wherever the solve puts it; a key in between
// gives it the tracks it lacks (docs/solver.md, "The motion file it writes").
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace kagami {

struct UnseenAtKeys {
  int from = 0, to = 0;            // the two keys
  std::vector<std::string> links;  // shown between them, hidden at both
  int frame = 0;                   // the frame between them where most of their points show
};

// `shown[l][i]`: how many of link l's surface points are visible at frame first_frame + i.
// A link is hidden at a key where fewer than `hidden_below` of its points show, and shown between
// two keys when at least `shown_from` of them show in at least `min_frames` frames there.
// `keys` ascending; one entry per pair of consecutive keys with such links, in order.
std::vector<UnseenAtKeys> unseen_at_keys(const std::vector<std::string>& names,
                                         const std::vector<std::vector<int>>& shown,
                                         int first_frame, const std::vector<int>& keys,
                                         int hidden_below = 2, int shown_from = 3,
                                         int min_frames = 3);

// The report's list: per entry its keys, links, frame and unseen_message.
nlohmann::json unseen_to_json(const std::vector<UnseenAtKeys>& unseen);

// One line for people: "hand_r and foot_r are in view between the keys at 41 and 60 but hidden
// at both, so no point tracks reach them there; a key between (at frame 50 most of them show)
// would give them some".
std::string unseen_message(const UnseenAtKeys& u);

}  // namespace kagami

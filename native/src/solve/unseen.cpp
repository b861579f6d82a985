// Links in view between two keys but hidden at both (kagami/unseen.hpp).
#include "solve/unseen.hpp"

#include <cstdlib>
#include <stdexcept>

namespace kagami {

std::vector<UnseenAtKeys> unseen_at_keys(const std::vector<std::string>& names,
                                         const std::vector<std::vector<int>>& shown,
                                         int first_frame, const std::vector<int>& keys,
                                         int hidden_below, int shown_from, int min_frames) {
  if (shown.size() != names.size())
    throw std::invalid_argument("unseen_at_keys: one row of counts per link");
  std::vector<UnseenAtKeys> out;
  auto count = [&](size_t l, int frame) {
    const int i = frame - first_frame;
    return i >= 0 && i < static_cast<int>(shown[l].size()) ? shown[l][i] : 0;
  };
  for (size_t k = 0; k + 1 < keys.size(); ++k) {
    const int a = keys[k], b = keys[k + 1];
    UnseenAtKeys u;
    u.from = a;
    u.to = b;
    std::vector<size_t> flagged;
    for (size_t l = 0; l < names.size(); ++l) {
      if (count(l, a) >= hidden_below || count(l, b) >= hidden_below) continue;
      int frames = 0;
      for (int f = a + 1; f < b; ++f) frames += count(l, f) >= shown_from;
      if (frames < min_frames) continue;
      flagged.push_back(l);
      u.links.push_back(names[l]);
    }
    if (flagged.empty()) continue;
    // The frame where most of their points show; of equals, the one nearest the middle.
    int best = -1, best_sum = -1;
    for (int f = a + 1; f < b; ++f) {
      int sum = 0;
      for (size_t l : flagged) sum += count(l, f);
      const bool nearer = std::abs(2 * f - a - b) < std::abs(2 * best - a - b);
      if (sum > best_sum || (sum == best_sum && nearer)) best = f, best_sum = sum;
    }
    u.frame = best;
    out.push_back(u);
  }
  return out;
}

nlohmann::json unseen_to_json(const std::vector<UnseenAtKeys>& unseen) {
  nlohmann::json out = nlohmann::json::array();
  for (const UnseenAtKeys& u : unseen)
    out.push_back({{"keys", {u.from, u.to}},
                   {"links", u.links},
                   {"frame", u.frame},
                   {"message", unseen_message(u)}});
  return out;
}

std::string unseen_message(const UnseenAtKeys& u) {
  std::string names;
  for (size_t i = 0; i < u.links.size(); ++i) {
    if (i > 0) names += i + 1 == u.links.size() ? " and " : ", ";
    names += u.links[i];
  }
  const bool one = u.links.size() == 1;
  const std::string them = one ? "it" : "them";
  return names + (one ? " is" : " are") + " in view between the keys at " + std::to_string(u.from) +
         " and " + std::to_string(u.to) + " but hidden at both, so no point tracks reach " + them +
         " there; a key between (at frame " + std::to_string(u.frame) +
         (one ? " it shows most" : " most of them show") + ") would give " + them + " some";
}

}  // namespace kagami

// Links in view between two keys but hidden at both (kagami/unseen.hpp).
#include <gtest/gtest.h>

#include "solve/unseen.hpp"

namespace {

using kagami::unseen_at_keys;

TEST(UnseenAtKeys, FindsALinkHiddenAtBothKeysOfAStretchAndInViewBetween) {
  // Frames 1..11, keys 1, 6 and 11. "foot" is hidden at 6 and 11 and in view at 8-10 (most at
  // 9); "hand" is hidden at 1 and 6 but in view at only two frames between; "head" is always in
  // view.
  const std::vector<std::string> names = {"head", "hand", "foot"};
  const std::vector<std::vector<int>> shown = {
      {9, 9, 9, 9, 9, 9, 9, 9, 9, 9, 9},
      {0, 5, 5, 0, 0, 1, 0, 0, 0, 0, 0},
      {8, 8, 8, 8, 8, 1, 4, 6, 9, 6, 0},
  };
  const auto u = unseen_at_keys(names, shown, 1, {1, 6, 11});
  ASSERT_EQ(u.size(), 1u);
  EXPECT_EQ(u[0].from, 6);
  EXPECT_EQ(u[0].to, 11);
  EXPECT_EQ(u[0].links, std::vector<std::string>{"foot"});
  EXPECT_EQ(u[0].frame, 9);
  const std::string message = kagami::unseen_message(u[0]);
  EXPECT_EQ(message,
            "foot is in view between the keys at 6 and 11 but hidden at both, so no point tracks "
            "reach it there; a key between (at frame 9 it shows most) would give it some");
  const nlohmann::json j = kagami::unseen_to_json(u);
  ASSERT_EQ(j.size(), 1u);
  EXPECT_EQ(j[0]["keys"], nlohmann::json::array({6, 11}));
  EXPECT_EQ(j[0]["frame"], 9);
  EXPECT_EQ(j[0]["message"], message);
}

TEST(UnseenAtKeys, GroupsTheLinksOfAStretchAndPrefersTheMiddleOfEqualFrames) {
  const std::vector<std::string> names = {"forearm", "hand"};
  // Keys 0 and 6; both hidden at the keys and in view at frames 1-5 equally.
  const std::vector<std::vector<int>> shown = {{0, 4, 4, 4, 4, 4, 1}, {1, 3, 3, 3, 3, 3, 0}};
  const auto u = unseen_at_keys(names, shown, 0, {0, 6});
  ASSERT_EQ(u.size(), 1u);
  EXPECT_EQ(u[0].links, (std::vector<std::string>{"forearm", "hand"}));
  EXPECT_EQ(u[0].frame, 3);
  EXPECT_NE(kagami::unseen_message(u[0]).find("forearm and hand are in view"), std::string::npos);
}

TEST(UnseenAtKeys, NothingWithOneKeyOrNoHiddenLinkAndCountsMustMatchTheLinks) {
  const std::vector<std::string> names = {"a"};
  EXPECT_TRUE(unseen_at_keys(names, {{0, 5, 5, 5, 0}}, 1, {1}).empty());
  EXPECT_TRUE(unseen_at_keys(names, {{3, 5, 5, 5, 3}}, 1, {1, 5}).empty());
  EXPECT_EQ(unseen_at_keys(names, {{0, 5, 5, 5, 0}}, 1, {1, 5}).size(), 1u);
  EXPECT_THROW(unseen_at_keys(names, {}, 1, {1, 5}), std::invalid_argument);
}

}  // namespace

// The settings table: every key is documented in docs/solver.md, both presets read back through
// the parser, and a bad value is named by its key.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "kagami/settings.hpp"

namespace {

TEST(SettingsTable, DocsNameEveryKey) {
  std::ifstream in(std::string(KAGAMI_SOURCE_DIR) + "/docs/solver.md");
  ASSERT_TRUE(in) << "docs/solver.md";
  std::stringstream text;
  text << in.rdbuf();
  const std::vector<kagami::SolverSettingDoc> docs = kagami::solver_setting_docs();
  EXPECT_GT(docs.size(), 50u);
  for (const kagami::SolverSettingDoc& d : docs) {
    EXPECT_NE(text.str().find("`" + d.key + "`"), std::string::npos)
        << "docs/solver.md does not mention `" << d.key << "`";
    EXPECT_FALSE(d.doc.empty()) << d.key;
    EXPECT_EQ(d.doc.find('\n'), std::string::npos) << d.key;
  }
}

TEST(SettingsTable, PresetsAreTheTablesColumns) {
  const nlohmann::json defaults = kagami::settings_to_json(kagami::settings_for_mode("default"));
  const nlohmann::json paper = kagami::settings_to_json(kagami::settings_for_mode("paper"));
  for (const kagami::SolverSettingDoc& d : kagami::solver_setting_docs()) {
    EXPECT_EQ(defaults.at(d.key), d.default_value) << d.key;
    EXPECT_EQ(paper.at(d.key), d.paper_value) << d.key;
  }
  EXPECT_EQ(defaults.size(), kagami::solver_setting_docs().size());
}

TEST(SettingsTable, BadValuesNameTheKey) {
  kagami::SolverSettings s;
  auto message = [&](const nlohmann::json& block) {
    try {
      kagami::apply_solver_block(s, block, "shot.json: solver");
    } catch (const kagami::ShotError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message({{"sweeps", 0}}),
            "shot.json: solver.sweeps: must be a whole number in [1, 20], got 0");
  EXPECT_EQ(message({{"tukey_sigma", 0}}), "shot.json: solver.tukey_sigma: must be > 0, got 0");
  EXPECT_EQ(message({{"alpha", -1}}), "shot.json: solver.alpha: must be >= 0, got -1");
  EXPECT_EQ(message({{"min_facing", 1}}), "shot.json: solver.min_facing: must be in [0, 1), got 1");
  EXPECT_EQ(message({{"knot_spacing", 1}}),
            "shot.json: solver.knot_spacing: must be 0 (no extra knots) or at least 2");
  EXPECT_EQ(message({{"pyramid", {1, 2}}}),
            "shot.json: solver.pyramid: levels must run coarse to fine (decreasing)");
  EXPECT_EQ(message({{"retrack", 1}}), "shot.json: solver.retrack: must be true or false");
  EXPECT_EQ(message({{"alpah", 1}})
                .rfind("shot.json: solver.alpah: unknown setting (known: "
                       "alpha, anchor, anchor_keys, background_pull, ",
                       0),
            0u);
}

}  // namespace

// Sanity test that the core library links and reports its version.
#include <gtest/gtest.h>

#include <string>

#include "kagami/version.hpp"

TEST(Version, IsSemantic) { EXPECT_EQ(std::string(kagami::version()).substr(0, 2), "0."); }

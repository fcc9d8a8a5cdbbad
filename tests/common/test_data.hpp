#pragma once
// Access to the real recordings in ../shared/data: a test that needs them skips with a visible message where
// they are absent (a user's fresh clone) and fails instead when CI=true, so CI can never skip them silently.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace liwo::test {

inline std::filesystem::path sharedDataDir() {
  if (const char* env = std::getenv("LIWO_SHARED_DATA_DIR"); env != nullptr && *env != '\0') return env;
  return LIWO_SHARED_DATA_DIR;
}

inline bool runningInCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

inline std::filesystem::path sourceDir() { return LIWO_SOURCE_DIR; }

}  // namespace liwo::test

// Sets `var` to sharedDataDir()/rel, or skips (fails under CI=true) when that path does not exist.
#define LIWO_REQUIRE_SHARED_DATA(var, rel)                                                                \
  const std::filesystem::path var = ::liwo::test::sharedDataDir() / (rel);                               \
  if (!std::filesystem::exists(var)) {                                                                  \
    if (::liwo::test::runningInCi()) {                                                                  \
      FAIL() << "shared data missing under CI=true: " << var;                                           \
    }                                                                                                   \
    GTEST_SKIP() << "shared data not found (" << var << "); set LIWO_SHARED_DATA_DIR to run this test"; \
  }

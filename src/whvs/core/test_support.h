// Helpers for GoogleTest suites (header-only; include from *_test.cc only): temporary folders
// (one root per test program and process, removed when the program ends, and a fresh folder
// per test) and an expectation on whvs::Error messages.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <initializer_list>
#include <string>
#include <system_error>

#include "whvs/core/error.h"

namespace whvs::testing {

// <tmp>/whvs_test_<program>_<pid>
inline std::filesystem::path TestRoot() {
  static const std::filesystem::path root = [] {
    const auto* info = ::testing::UnitTest::GetInstance();
    const std::string suite = info && info->current_test_suite() ? info->current_test_suite()->name() : "test";
    return std::filesystem::temp_directory_path() / ("whvs_test_" + suite + "_" + std::to_string(::getpid()));
  }();
  return root;
}

// The whole content of `file` ("" when it cannot be read).
inline std::string ReadBytes(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Replaces `file` by a new file (removing the old one first: truncating a file in place can
// make the file system flush it on every close, which makes thousands of writes slow).
inline void WriteBytes(const std::filesystem::path& file, const std::string& bytes) {
  std::filesystem::remove(file);
  std::ofstream out(file, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// A fresh, empty folder named after the running test.
inline std::filesystem::path TestDir() {
  struct Cleanup : ::testing::Environment {
    void TearDown() override {
      std::error_code ec;
      std::filesystem::remove_all(TestRoot(), ec);
    }
  };
  static const auto* const cleanup = ::testing::AddGlobalTestEnvironment(new Cleanup);
  (void)cleanup;
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path dir = TestRoot() / (std::string(info->test_suite_name()) + "." + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Expects fn() to throw whvs::Error whose message contains every one of `parts`.
inline void ExpectError(const std::function<void()>& fn, std::initializer_list<std::string> parts) {
  try {
    fn();
    ADD_FAILURE() << "expected whvs::Error";
  } catch (const Error& e) {
    const std::string what = e.what();
    for (const std::string& p : parts)
      EXPECT_NE(what.find(p), std::string::npos) << "message: " << what << "\nmissing: " << p;
  }
}

}  // namespace whvs::testing

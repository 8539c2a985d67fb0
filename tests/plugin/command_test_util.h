// Helpers for tests that run the quarch executable and inspect files.
#pragma once

#include <sys/wait.h>
#include <unistd.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace quarch {
namespace test {

struct CommandResult {
  int exit_code = -1;
  std::string out;     // stdout
  std::string err;     // stderr
  std::string output;  // stdout then stderr
};

// Runs build/bin/quarch with the given arguments (a shell command line).
inline CommandResult RunQuarch(const std::string& args) {
  static int counter = 0;
  const std::string stem = "quarch_cmd_" + std::to_string(::getpid()) + "_" + std::to_string(counter++);
  const std::filesystem::path out = std::filesystem::temp_directory_path() / (stem + ".out");
  const std::filesystem::path err = std::filesystem::temp_directory_path() / (stem + ".err");
  const std::string cmd = std::string(QUARCH_BINARY_DIR) + "/bin/quarch " + args + " > " +
                          out.string() + " 2> " + err.string();
  const int status = std::system(cmd.c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  r.out = slurp(out);
  r.err = slurp(err);
  r.output = r.out + r.err;
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

inline std::string FileBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The last line of the output that starts with "ERROR: ", or "".
inline std::string ErrorLine(const std::string& output) {
  std::string line, last;
  std::istringstream s(output);
  while (std::getline(s, line)) {
    if (line.rfind("ERROR: ", 0) == 0) last = line;
  }
  return last;
}

// A fresh folder per test (named after it), removed afterwards unless
// QUARCH_KEEP_TEST_FILES is set.
inline std::filesystem::path MakeTestDir(const std::string& prefix) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      (prefix + "_" + std::to_string(::getpid()) + "_" + info->test_suite_name() + "_" +
       info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

inline void RemoveTestDir(const std::filesystem::path& dir) {
  if (!std::getenv("QUARCH_KEEP_TEST_FILES")) std::filesystem::remove_all(dir);
}

// A test fixture with a fresh folder dir_ per test (MakeTestDir / RemoveTestDir).
class TestDirFixture : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTestDir("quarch"); }
  void TearDown() override { RemoveTestDir(dir_); }
  std::filesystem::path dir_;
};

}  // namespace test
}  // namespace quarch

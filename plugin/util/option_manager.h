// Command-line options in COLMAP's manner, over boost::program_options:
// `--database_path DB`, dotted names such as `--SelfCalibration.method`, and
// `-h` / `--help` printing every option with its default.
//
//   OptionManager options("database_info", "Validates and summarises a database.");
//   std::string database_path;
//   options.AddRequiredOption("database_path", &database_path, "COLMAP database");
//   if (!options.Parse(argc, argv)) return options.exit_code();
#pragma once

#include <boost/program_options.hpp>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace quarch {

class OptionManager {
 public:
  OptionManager(std::string command, std::string description);

  template <typename T>
  void AddRequiredOption(const std::string& name, T* value, const std::string& help) {
    desc_->add_options()(name.c_str(),
                         boost::program_options::value<T>(value)->required(),
                         (help + " (required)").c_str());
  }

  template <typename T>
  void AddDefaultOption(const std::string& name, T* value, const std::string& help) {
    desc_->add_options()(name.c_str(),
                         boost::program_options::value<T>(value)->default_value(*value),
                         help.c_str());
  }

  // Parses argv (argv[0] is the command name). Returns true if the command
  // should run. Returns false after printing help (exit_code() == 0) or a
  // one-line error (exit_code() == EXIT_FAILURE).
  bool Parse(int argc, char** argv);
  int exit_code() const { return exit_code_; }

  // Every option as "--name value" lines, for reports.
  std::vector<std::pair<std::string, std::string>> Values() const;

  void PrintHelp() const;

 private:
  std::string command_;
  std::string description_;
  std::unique_ptr<boost::program_options::options_description> desc_;
  boost::program_options::variables_map vmap_;
  int exit_code_ = 0;
};

// Runs the body of a command after Parse: a quarch::InputError (bad user
// input: a missing file, a corrupt database, too few views) is printed as one
// line "ERROR: <message>" on stderr and gives EXIT_FAILURE; other exceptions
// (programmer errors) propagate to main. The body returns the exit code.
int RunCommandBody(const std::function<int()>& body);

}  // namespace quarch

#include "plugin/util/option_manager.h"

#include <cstdlib>
#include <iostream>
#include <sstream>

#include "calib/util/check.h"

namespace po = boost::program_options;

namespace quarch {

OptionManager::OptionManager(std::string command, std::string description)
    : command_(std::move(command)),
      description_(std::move(description)),
      desc_(std::make_unique<po::options_description>("Options")) {
  desc_->add_options()("help,h", "print this help and exit");
}

void OptionManager::PrintHelp() const {
  std::cout << "Usage: quarch " << command_ << " [options]\n\n"
            << description_ << "\n\n"
            << *desc_ << std::endl;
}

bool OptionManager::Parse(int argc, char** argv) {
  try {
    // argv[0] is the command.
    po::store(po::command_line_parser(argc, argv).options(*desc_).run(), vmap_);
    if (vmap_.count("help")) {
      PrintHelp();
      exit_code_ = EXIT_SUCCESS;
      return false;
    }
    po::notify(vmap_);
  } catch (const std::exception& e) {
    std::cerr << "ERROR: quarch " << command_ << ": " << e.what()
              << " (see quarch " << command_ << " -h)" << std::endl;
    exit_code_ = EXIT_FAILURE;
    return false;
  }
  return true;
}

namespace {
template <typename T>
bool TryFormat(const boost::any& value, std::string* out) {
  if (const T* v = boost::any_cast<T>(&value)) {
    std::ostringstream s;
    s << *v;
    *out = s.str();
    return true;
  }
  return false;
}
}  // namespace

std::vector<std::pair<std::string, std::string>> OptionManager::Values() const {
  std::vector<std::pair<std::string, std::string>> values;
  for (const auto& [name, variable] : vmap_) {
    if (name == "help") continue;
    std::string text;
    const boost::any& v = variable.value();
    if (TryFormat<std::string>(v, &text) || TryFormat<int>(v, &text) ||
        TryFormat<double>(v, &text) || TryFormat<bool>(v, &text) ||
        TryFormat<size_t>(v, &text) || TryFormat<int64_t>(v, &text)) {
      values.emplace_back(name, text);
    } else {
      values.emplace_back(name, "?");
    }
  }
  return values;
}

int RunCommandBody(const std::function<int()>& body) {
  try {
    return body();
  } catch (const InputError& e) {
    std::cerr << "ERROR: " << e.what() << std::endl;
    return EXIT_FAILURE;
  }
}

}  // namespace quarch

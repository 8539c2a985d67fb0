// quarch <command> [--options]: the command-line entry point.
#include <cstdlib>
#include <cstring>
#include <functional>
#include <iomanip>
#include <iostream>
#include <string>
#include <vector>

#include "plugin/exe/commands.h"

namespace {

struct Command {
  const char* name;
  std::function<int(int, char**)> run;
  const char* description;
};

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"calibrate_projective", quarch::RunCalibrateProjective,
       "Self-calibrate a projective reconstruction (JSON): K, plane at infinity, metric cameras."},
      {"database_info", quarch::RunDatabaseInfo,
       "Validate a COLMAP database (every row) and print its summary."},
      {"database_write_camera", quarch::RunDatabaseWriteCamera,
       "Set the model and params of one camera of a database (with a backup)."},
      {"model_converter", quarch::RunModelConverter,
       "Convert a COLMAP sparse model between BIN and TXT."},
      {"projective_bundle_adjuster", quarch::RunProjectiveBundleAdjuster,
       "Refine a projective reconstruction (JSON) by robust projective bundle adjustment."},
      {"projective_reconstructor", quarch::RunProjectiveReconstructor,
       "Projective reconstruction (JSON) from a database's keypoints and verified matches."},
      {"self_calibrator", quarch::RunSelfCalibrator,
       "Database in, calibrated metric model out: the whole stage."},
  };
  return commands;
}

int PrintUsage(std::ostream& out) {
  out << "quarch: full self-calibration of one unknown camera for COLMAP.\n\n"
      << "Usage:\n  quarch <command> [options]\n  quarch <command> -h\n  quarch help\n\n"
      << "Commands:\n";
  for (const auto& c : Commands()) {
    out << "  " << std::left << std::setw(28) << c.name << c.description << "\n";
  }
  return EXIT_SUCCESS;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    PrintUsage(std::cerr);
    return EXIT_FAILURE;
  }
  const std::string name = argv[1];
  if (name == "help" || name == "-h" || name == "--help") return PrintUsage(std::cout);
  for (const auto& c : Commands()) {
    if (name == c.name) {
      try {
        // The command sees argv[0] = its own name.
        return c.run(argc - 1, argv + 1);
      } catch (const std::exception& e) {
        std::cerr << "ERROR: " << e.what() << std::endl;
        return EXIT_FAILURE;
      }
    }
  }
  std::cerr << "ERROR: unknown command '" << name << "' (see quarch help)" << std::endl;
  return EXIT_FAILURE;
}

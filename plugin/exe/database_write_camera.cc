#include "plugin/exe/database_write_camera.h"

#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "calib/util/check.h"
#include "plugin/camera_models.h"
#include "plugin/exe/commands.h"
#include "plugin/util/option_manager.h"

namespace quarch {
namespace {

std::vector<double> ParseParams(const std::string& text) {
  std::vector<double> params;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t end = 0;
    double v = 0;
    try {
      v = std::stod(item, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    while (end < item.size() && std::isspace(static_cast<unsigned char>(item[end]))) ++end;
    if (end == 0 || end != item.size()) {
      throw InputError(StrCat("--params: '", item, "' is not a number"));
    }
    params.push_back(v);
  }
  return params;
}

}  // namespace

bool DatabaseWriteCameraCommandOptions::Check() const {
  if (database_path.empty()) throw InputError("--database_path is empty");
  if (params.empty()) throw InputError("--params is empty");
  return true;
}

DatabaseWriteCameraResult RunDatabaseWriteCameraImpl(
    const DatabaseWriteCameraCommandOptions& options, std::ostream& out) {
  options.Check();
  const int model_id = CameraModelNameToId(options.camera_model);
  const std::vector<double> params = ParseParams(options.params);
  DatabaseWriteCameraOptions write;
  write.backup = options.backup;
  const DatabaseWriteCameraResult result = WriteCameraToDatabase(
      options.database_path, options.camera_id, model_id, params, options.prior_focal_length,
      write);
  out << std::setprecision(17) << "Camera " << options.camera_id << " of "
      << options.database_path << ": " << CameraModelIdToName(result.old_camera.model_id);
  for (double p : result.old_camera.params) out << " " << p;
  out << " -> " << CameraModelIdToName(result.new_camera.model_id);
  for (double p : result.new_camera.params) out << " " << p;
  out << "\n";
  if (!result.backup_path.empty()) out << "Backup: " << result.backup_path << "\n";
  return result;
}

int RunDatabaseWriteCamera(int argc, char** argv) {
  DatabaseWriteCameraCommandOptions options;
  OptionManager manager(
      "database_write_camera",
      "Sets the model and params of one camera of a COLMAP database (3.x or 4.x) in one "
      "transaction, after validating the database and copying it to <db>.bak (or .bak.N).");
  manager.AddRequiredOption("database_path", &options.database_path, "COLMAP database");
  manager.AddDefaultOption("camera_id", &options.camera_id, "camera to change");
  manager.AddDefaultOption("camera_model", &options.camera_model,
                           "COLMAP camera model name, e.g. PINHOLE, SIMPLE_RADIAL, OPENCV");
  manager.AddRequiredOption("params", &options.params,
                            "comma-separated params in the model's order, e.g. fx,fy,cx,cy");
  manager.AddDefaultOption("prior_focal_length", &options.prior_focal_length,
                           "mark the focal length as known (1/0)");
  manager.AddDefaultOption("backup", &options.backup, "copy the database to <db>.bak first (1/0)");
  if (!manager.Parse(argc, argv)) return manager.exit_code();
  return RunCommandBody([&] {
    RunDatabaseWriteCameraImpl(options, std::cout);
    return EXIT_SUCCESS;
  });
}

}  // namespace quarch

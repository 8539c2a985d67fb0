#include "plugin/exe/model_converter.h"

#include <cstdlib>
#include <iostream>

#include "calib/util/check.h"
#include "plugin/exe/commands.h"
#include "plugin/model.h"
#include "plugin/util/option_manager.h"

namespace quarch {

bool ModelConverterOptions::Check() const {
  return !input_path.empty() && !output_path.empty() && !output_type.empty();
}

ModelConverterSummary RunModelConverterImpl(const ModelConverterOptions& options) {
  if (!options.Check()) {
    throw InputError("model_converter: --input_path, --output_path and --output_type are required");
  }
  const ModelFormat output_format = ModelFormatFromName(options.output_type);
  ModelConverterSummary summary;
  const bool binary = ExistsSparseModel(options.input_path, ModelFormat::kBinary);
  summary.input_format = ModelFormatName(binary ? ModelFormat::kBinary : ModelFormat::kText);
  const SparseModel model = ReadSparseModel(options.input_path);
  WriteSparseModel(model, options.output_path, output_format);
  summary.num_cameras = model.cameras.size();
  summary.num_images = model.images.size();
  summary.num_points3D = model.points3D.size();
  summary.num_observations = model.NumObservations();
  return summary;
}

int RunModelConverter(int argc, char** argv) {
  ModelConverterOptions options;
  OptionManager manager("model_converter",
                        "Converts a COLMAP sparse model between the binary (BIN) and the text "
                        "(TXT) format, byte-compatible with COLMAP 3.8. The output files are "
                        "written to a temporary directory and moved into place atomically.");
  manager.AddRequiredOption("input_path", &options.input_path,
                            "sparse model directory (cameras, images, points3D .bin or .txt)");
  manager.AddRequiredOption("output_path", &options.output_path,
                            "output model directory (created if missing)");
  manager.AddRequiredOption("output_type", &options.output_type, "BIN or TXT");
  if (!manager.Parse(argc, argv)) return manager.exit_code();
  return RunCommandBody([&] {
    const ModelConverterSummary s = RunModelConverterImpl(options);
    std::cout << "Converted " << s.input_format << " model " << options.input_path << " to "
              << ModelFormatName(ModelFormatFromName(options.output_type)) << " "
              << options.output_path << ": " << s.num_cameras << " cameras, " << s.num_images
              << " images, " << s.num_points3D << " points3D, " << s.num_observations
              << " observations" << std::endl;
    return EXIT_SUCCESS;
  });
}

}  // namespace quarch

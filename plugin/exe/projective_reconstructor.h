// quarch projective_reconstructor: a COLMAP database in, a projective
// reconstruction out (the JSON format of plugin/projective_json.h).
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>

#include "projective/projective_reconstructor.h"

namespace quarch {

struct ProjectiveReconstructorCommandOptions {
  std::string database_path;  // required
  std::string output_path;    // required: the JSON file
  int64_t camera_id = -1;     // -1: the database's only camera
  // "pair" (default) or "factorization": reconstructor.initialization.
  std::string initialization = "pair";
  ProjectiveReconstructorOptions reconstructor;

  bool Check() const;
};

// The report as JSON (the "report" object of the output file).
nlohmann::json ProjectiveReconstructorReportToJson(const ProjectiveReconstructorReport& report,
                                                   const ProjectiveInput& input);

// Reads the database, reconstructs, writes the JSON. Throws InputError on bad
// input and on a failed reconstruction (then nothing is written).
ProjectiveReconstructorReport RunProjectiveReconstructorImpl(
    const ProjectiveReconstructorCommandOptions& options, std::ostream& out);

int RunProjectiveReconstructor(int argc, char** argv);

}  // namespace quarch

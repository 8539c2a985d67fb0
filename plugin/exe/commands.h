// The commands of the quarch executable. Each is a thin RunFoo(argc, argv)
// wrapper (option parsing, error reporting, exit code) over a testable
// RunFooImpl(options) declared beside it.
#pragma once

namespace quarch {

int RunCalibrateProjective(int argc, char** argv);
int RunDatabaseInfo(int argc, char** argv);
int RunDatabaseWriteCamera(int argc, char** argv);
int RunModelConverter(int argc, char** argv);
int RunProjectiveBundleAdjuster(int argc, char** argv);
int RunProjectiveReconstructor(int argc, char** argv);
int RunSelfCalibrator(int argc, char** argv);

}  // namespace quarch

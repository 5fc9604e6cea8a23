#pragma once
// The blort subcommands; each returns the process exit code.
namespace blort::cli {
int runTrack(int argc, char** argv);
int runDetect(int argc, char** argv);
int runBench(int argc, char** argv);
int runDemo(int argc, char** argv);
int runGenerate(int argc, char** argv);
int runLearn(int argc, char** argv);
int runRecognize(int argc, char** argv);
/// `blort track --objects ...` (learned objects, recognition-initialised):
/// blort/cli/track_objects.cpp.
int runTrackObjects(int argc, char** argv);
/// `blort track --detect ...` (detected basic shapes, no models): blort/cli/track_detect.cpp.
int runTrackDetect(int argc, char** argv);
}  // namespace blort::cli

#include "blort/core/mesh.h"
namespace blort::cli {
/// The bundled default object: a 9 x 6 x 4 cm box with a packaging-like texture.
Mesh defaultBox(unsigned seed = 1);
}  // namespace blort::cli

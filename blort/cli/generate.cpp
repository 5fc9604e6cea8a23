// blort generate: renders a synthetic test sequence with ground truth to a directory.
#include <cmath>
#include <cstdio>

#include "args.h"
#include "blort/core/mesh.h"
#include "blort/gl/context.h"
#include "blort/synth/sequence.h"
#include "commands.h"

namespace blort::cli {
namespace {

const char* kGenerateHelp =
    "usage: blort generate --out DIR [options]\n\n"
    "Renders a textured object over a cluttered background along a known trajectory and writes\n"
    "DIR/frames/%04d.png, DIR/camera.yaml, DIR/groundtruth.csv and DIR/model.obj.\n\n"
    "  --out DIR          output directory\n"
    "  --model M          model to render (default: a textured 9x6x4 cm box)\n"
    "  --scale S          model scale [1]\n"
    "  --variant V        regular|light|noise|occlusion [regular]\n"
    "  --frames N         number of frames [150]\n"
    "  --distance D       mean distance in metres [0.5]\n"
    "  --seed S           random seed [1]\n"
    "  --gl-backend B     auto|egl-device|egl-surfaceless|osmesa\n";

}  // namespace

Mesh defaultBox(unsigned seed) {
  const Eigen::Vector3f extents(0.09f, 0.06f, 0.04f);
  Mesh box = makeBox(extents, synth::makeBoxTexture(extents, seed));
  box.name = "box";
  return box;
}

int runGenerate(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kGenerateHelp);
      return 0;
    }
  const Args args(argc, argv, 2,
                  {"out", "model", "scale", "variant", "frames", "distance", "seed", "gl-backend"},
                  {});
  synth::SequenceSpec spec;
  spec.variant = synth::parseVariant(args.get("variant", "regular"));
  spec.frames = args.integer("frames", spec.frames);
  spec.distance_m = args.number("distance", spec.distance_m);
  spec.seed = static_cast<unsigned>(args.integer("seed", 1));
  spec.validate();
  MeshLoadOptions options;
  options.scale = args.number("scale", 1.0);
  if (!(options.scale > 0) || !std::isfinite(options.scale))
    throw Error("option --scale: '" + args.get("scale") + "' is not a positive number");
  const Mesh mesh =
      args.has("model") ? loadMesh(args.get("model"), options) : defaultBox(spec.seed);
  auto context = gl::Context::create(gl::parseBackend(args.get("gl-backend", "auto")));
  const std::string dir = args.require("out");
  std::fprintf(stderr, "blort generate: %d frames (%s) into %s\n", spec.frames,
               synth::toString(spec.variant), dir.c_str());
  synth::generateSequence(dir, *context, mesh, spec);
  std::printf("wrote %s/{frames/%%04d.png,camera.yaml,groundtruth.csv,model.obj}\n", dir.c_str());
  return 0;
}

}  // namespace blort::cli

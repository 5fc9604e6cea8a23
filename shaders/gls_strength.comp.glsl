#version 430 core
// GlSampleLikelihood: the camera edges' spread strength at the current coarseness, computed once
// per frame and coarseness, so that the evaluation (gls_evaluate.comp.glsl) reads two words for
// the four bilinear taps instead of four distance codes and then their strengths: those
// scattered camera reads are the evaluation's cost (on llvmpipe, where every storage-buffer read
// is a scalar load per lane, three fewer of them per sample made it ~25% faster).
layout(local_size_x = 256) in;

// Distance codes of the spread camera edges over the ROI, row-major, four bytes to a word
// (pixel i in byte i % 4 of word i / 4, low to high).
layout(std430, binding = 0) readonly buffer DistanceCodes { uint distance_codes[]; };
// Strength of each distance code at the current coarseness (CpuLikelihood::strengthOfDistance).
layout(std430, binding = 1) readonly buffer Strengths { float strength_of_distance[256]; };
// gls_evaluate.comp.glsl's CameraTaps: this pass writes x, the pixel's strength and its right
// neighbour's in [0, 1] as 16-bit fixed point (the pixel's in the low half); y (orientations)
// is uploaded per frame.
layout(std430, binding = 2) buffer CameraTaps { uvec2 camera_taps[]; };

uniform int u_pixels;

uint strength16(int i) {
  if (i >= u_pixels) return 0u;
  uint code = (distance_codes[i >> 2] >> (8 * (i & 3))) & 255u;
  float strength = clamp(strength_of_distance[code], 0.0, 1.0);
  return uint(strength * 65535.0 + 0.5);
}

// Four pixels per invocation (five strengths): on llvmpipe the per-invocation cost outweighs
// the pass's few loads.
void main() {
  int first = 4 * int(gl_GlobalInvocationID.x);
  if (first >= u_pixels) return;
  uint s[5];
  for (int k = 0; k < 5; ++k) s[k] = strength16(first + k);
  for (int k = 0; k < 4 && first + k < u_pixels; ++k)
    camera_taps[first + k].x = s[k] | (s[k + 1] << 16);
}

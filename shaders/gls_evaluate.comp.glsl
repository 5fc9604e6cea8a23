#version 430 core
// GlSampleLikelihood: the CPU likelihood's evaluation (CpuLikelihood::evaluateSamples) on the
// GPU. One workgroup per particle: its lanes project the object's surface-attached texture-edge
// samples and sample its geometry-edge candidates in the particle's view, look up the spread
// camera edges there and sum m = sum Phi and n = sum |edge| with a shared-memory reduction, so
// two floats per particle travel back. No rasterisation, hence no tile atlas and no resampling
// of the edge texture: the same function as the CPU backend, summed in another order.
// 64 lanes per particle; on llvmpipe 8 to 64 lanes, with or without the shared-memory
// reduction (lane sums summed on the CPU instead), ran within 10% of each other.
#define GROUP 64
layout(local_size_x = GROUP) in;

// Texture-edge samples: object-frame position and orientation code of the representative view.
layout(std430, binding = 0) readonly buffer Samples { vec4 samples[]; };
// Geometry-edge candidates, 6 vec4 each (CpuLikelihood::PackedObject).
layout(std430, binding = 1) readonly buffer Candidates { vec4 candidates[]; };
// Spread camera edges over the ROI, row-major, per pixel: x = its strength and its right
// neighbour's at the current coarseness, 16-bit fixed point, low half first
// (gls_strength.comp.glsl); y = the orientation codes of the pixel, its right, lower and
// lower-right neighbours, a byte each, low to high. Side by side, so that a sample's top taps
// and their orientations share a cache line.
layout(std430, binding = 2) readonly buffer CameraTaps { uvec2 camera_taps[]; };
// Per particle: the three rows of K [R | t], then the eye position in the object frame.
layout(std430, binding = 3) readonly buffer Poses { vec4 poses[]; };
layout(std430, binding = 4) writeonly buffer Scores { vec2 scores[]; };
// Geometry work items (GlSampleLikelihood's pieceWorkItems): candidate, piece | pieces << 16.
layout(std430, binding = 5) readonly buffer WorkItems { ivec2 work_items[]; };

uniform int u_samples;
uniform int u_work_items;
uniform vec4 u_roi;            // x, y, width, height of the camera-edge ROI (whole pixels)
uniform vec2 u_image;          // image width, height (pixels)
uniform float u_fx;            // focal length (pixels), for the projected face widths
uniform float u_geometry_weight;
uniform float u_full_width_px;  // CpuLikelihood::fullWidthPx

shared vec2 partial[GROUP];

// blort::edgeCorrelationTable computed, not looked up (one load fewer per sample; the same
// float operations, so the same values): Phi falls linearly from 1 at equal orientations to 0
// at perpendicular ones, the difference d in 256ths of pi folded to 0..128.
float phi(uint d) {
  return 1.0 - float(min(d, 256u - d)) / 128.0;
}

// Bilinear strength at (fu, fv) times Phi against the nearest pixel's orientation
// (CpuLikelihood's cameraMatch); three loads for the four taps.
float cameraMatch(float fu, float fv, uint code) {
  float ru = fu - u_roi.x, rv = fv - u_roi.y;
  if (!(ru >= 0.0 && rv >= 0.0 && ru < u_roi.z - 1.0 && rv < u_roi.w - 1.0)) return 0.0;
  int iu = int(ru), iv = int(rv), width = int(u_roi.z);
  float au = ru - float(iu), av = rv - float(iv);
  int i0 = iv * width + iu;
  uvec2 top = camera_taps[i0];
  uint bottom = camera_taps[i0 + width].x;
  const float kUnit = 1.0 / 65535.0;
  float s = kUnit * ((1.0 - av) * ((1.0 - au) * float(top.x & 65535u) + au * float(top.x >> 16)) +
                     av * ((1.0 - au) * float(bottom & 65535u) + au * float(bottom >> 16)));
  if (s <= 0.0) return 0.0;
  uint tap = (av >= 0.5 ? 2u : 0u) + (au >= 0.5 ? 1u : 0u);
  uint nearest = top.y >> (8u * tap);
  return s * phi((code - nearest) & 255u);
}

// blort::orientationCode: gradient orientation mod pi in 256 steps, same polynomial arctangent.
uint orientationCode(float gx, float gy) {
  float ax = abs(gx), ay = abs(gy);
  float big = max(ax, ay), small = min(ax, ay);
  float a = big > 0.0 ? small / big : 0.0;
  float s = a * a;
  float theta =
      a * (0.999866329 +
           s * (-0.330304774 + s * (0.180159244 + s * (-0.085156270 + s * 0.020845073))));
  const float kPi = 3.14159265358979;
  if (ay > ax) theta = 0.5 * kPi - theta;
  if (gx < 0.0) theta = kPi - theta;
  if (gy < 0.0) theta = kPi - theta;
  return uint(int(theta * (256.0 / kPi) + 0.5)) & 255u;
}

bool insideImage(float fu, float fv) {
  return fu >= -0.5 && fv >= -0.5 && fu < u_image.x - 0.5 && fv < u_image.y - 0.5;
}

// CpuLikelihood::edgeVisibility.
float edgeVisibility(int c, vec3 eye) {
  vec4 left_plane = candidates[6 * c + 2], right_plane = candidates[6 * c + 3];
  vec4 widths = candidates[6 * c + 5];
  float left = dot(left_plane.xyz, eye) - left_plane.w;
  float right = dot(right_plane.xyz, eye) - right_plane.w;
  if (widths.z < 0.5) return (left > 0.0) != (right > 0.0) ? 1.0 : 0.0;
  if (left <= 0.0 && right <= 0.0) return 0.0;
  vec3 to_eye = eye - candidates[6 * c + 4].xyz;
  float distance_sq = max(1e-12, dot(to_eye, to_eye));
  float widest = max(left > 0.0 ? left * widths.x : 0.0, right > 0.0 ? right * widths.y : 0.0);
  return min(1.0, widest * u_fx / distance_sq / u_full_width_px);
}

void main() {
  int particle = int(gl_WorkGroupID.x);
  int lane = int(gl_LocalInvocationIndex);
  vec4 P0 = poses[4 * particle], P1 = poses[4 * particle + 1], P2 = poses[4 * particle + 2];
  vec3 eye = poses[4 * particle + 3].xyz;

  float m = 0.0, n = 0.0;
  for (int k = lane; k < u_samples; k += GROUP) {
    vec4 X = vec4(samples[k].xyz, 1.0);
    float w = dot(P2, X);
    if (!(w > 1e-4)) continue;  // behind the camera, or a NaN pose
    float inv = 1.0 / w;
    float fu = dot(P0, X) * inv, fv = dot(P1, X) * inv;
    if (!insideImage(fu, fv)) continue;
    n += 1.0;
    m += cameraMatch(fu, fv, uint(samples[k].w));
  }

  // Geometry edges: each work item is a piece of one candidate's samples in this view.
  float gm = 0.0, gn = 0.0;
  for (int item = lane; item < u_work_items; item += GROUP) {
    int c = work_items[item].x, piece = work_items[item].y & 0xFFFF, pieces = work_items[item].y >> 16;
    float weight = edgeVisibility(c, eye);
    if (!(weight > 0.0)) continue;
    vec4 A = vec4(candidates[6 * c].xyz, 1.0), B = vec4(candidates[6 * c + 1].xyz, 1.0);
    float wa = dot(P2, A), wb = dot(P2, B);
    if (!(wa > 1e-4 && wb > 1e-4)) continue;
    float ua = dot(P0, A) / wa, va = dot(P1, A) / wa;
    float du = dot(P0, B) / wb - ua, dv = dot(P1, B) / wb - va;
    float len = sqrt(du * du + dv * dv);
    if (!(len >= 1.0 && len < 1e5)) continue;  // sub-pixel, or absurdly close to the camera
    uint code = orientationCode(-dv, du);
    float t0 = candidates[6 * c].w, span = candidates[6 * c + 1].w - t0;
    int count = int(len * span * candidates[6 * c + 4].w);
    // This piece's share of the view's samples: the pieces of a candidate cover 0..count once.
    int first = piece * count / pieces, last = (piece + 1) * count / pieces;
    for (int k = first; k < last; ++k) {
      float t = t0 + span * (float(k) + 0.5) / float(count);
      float fu = ua + t * du, fv = va + t * dv;
      if (!insideImage(fu, fv)) continue;
      gn += weight;
      gm += weight * cameraMatch(fu, fv, code);
    }
  }

  vec2 sum = vec2(m + u_geometry_weight * gm, n + u_geometry_weight * gn);
  partial[lane] = sum;
  barrier();
  for (int stride = GROUP / 2; stride > 0; stride >>= 1) {
    if (lane < stride) partial[lane] += partial[lane + stride];
    barrier();
  }
  if (lane == 0) scores[particle] = partial[0];
}

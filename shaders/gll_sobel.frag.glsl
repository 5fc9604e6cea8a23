#version 430 core
// GlLikelihood: Sobel gradient (3x3, scaled by 1/8 so it is in grey units per pixel) with
// BORDER_REFLECT_101, as cv::Sobel(..., 3, 1.0/8.0) in the CPU edge chain.
uniform sampler2D u_source;  // smoothed grey
uniform ivec2 u_size;        // region size in texels

layout(location = 0) out vec2 out_gradient;

// One reflection (regions are wider than the kernel); the clamp only guards degenerate sizes.
// Loop-free on purpose: a data-dependent loop here sends llvmpipe's optimiser into minutes.
int reflect101(int i, int n) {
  i = i < 0 ? -i : i;
  i = i >= n ? 2 * n - 2 - i : i;
  return clamp(i, 0, n - 1);
}

float at(ivec2 p, int dx, int dy) {
  ivec2 q = ivec2(reflect101(p.x + dx, u_size.x), reflect101(p.y + dy, u_size.y));
  return texelFetch(u_source, q, 0).r;
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  float gx = (at(p, 1, -1) - at(p, -1, -1)) + 2.0 * (at(p, 1, 0) - at(p, -1, 0)) +
             (at(p, 1, 1) - at(p, -1, 1));
  float gy = (at(p, -1, 1) - at(p, -1, -1)) + 2.0 * (at(p, 0, 1) - at(p, 0, -1)) +
             (at(p, 1, 1) - at(p, 1, -1));
  out_gradient = vec2(gx, gy) * 0.125;
}

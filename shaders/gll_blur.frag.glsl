#version 430 core
// GlLikelihood: one axis of the separable Gaussian over a region that starts at texel (0,0).
// Borders follow OpenCV's BORDER_REFLECT_101 so the result equals cv::GaussianBlur on the same
// region (the CPU edge chain). With GREY_FROM_BGR8 the source is the RGBA8 model render and is
// converted to grey like cv::cvtColor(BGR2GRAY) on 8-bit data, then scaled to [0,1].
#ifndef MAX_TAPS
#define MAX_TAPS 33
#endif
uniform sampler2D u_source;
uniform ivec2 u_size;   // region size in texels
uniform ivec2 u_axis;   // (1,0) horizontal pass, (0,1) vertical pass
uniform int u_radius;   // kernel half width, taps = 2*radius+1
uniform float u_kernel[MAX_TAPS];

layout(location = 0) out float out_value;

// One reflection (regions are wider than the kernel); the clamp only guards degenerate sizes.
// Loop-free on purpose: a data-dependent loop here sends llvmpipe's optimiser into minutes.
int reflect101(int i, int n) {
  i = i < 0 ? -i : i;
  i = i >= n ? 2 * n - 2 - i : i;
  return clamp(i, 0, n - 1);
}

float grey(ivec2 p) {
#ifdef GREY_FROM_BGR8
  // Fixed-point weights and rounding of OpenCV's 8-bit RGB->grey conversion.
  ivec3 c = ivec3(round(texelFetch(u_source, p, 0).rgb * 255.0));
  return float((c.r * 4899 + c.g * 9617 + c.b * 1868 + 8192) >> 14) / 255.0;
#else
  return texelFetch(u_source, p, 0).r;
#endif
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  float sum = 0.0;
  for (int k = -u_radius; k <= u_radius; ++k) {
    ivec2 q = p + k * u_axis;
    q = ivec2(reflect101(q.x, u_size.x), reflect101(q.y, u_size.y));
    sum += u_kernel[k + u_radius] * grey(q);
  }
  out_value = sum;
}

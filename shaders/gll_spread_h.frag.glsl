#version 430 core
// GlLikelihood camera edge spreading, pass 1 of 2 (a distance transform limited to R pixels,
// separable): for each pixel, the nearest thin edge pixel in its row within R. Output
// (dx, orientation), dx = 65535 when the row has none in reach.
uniform sampler2D u_thin;  // orientation or -1, ROI coordinates
uniform ivec2 u_size;      // ROI size
uniform int u_reach;       // R

layout(location = 0) out vec2 out_nearest;

float thinAt(ivec2 p) {
  if (p.x < 0 || p.x >= u_size.x) return -1.0;
  return texelFetch(u_thin, p, 0).r;
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  out_nearest = vec2(65535.0, 0.0);
  for (int d = 0; d <= u_reach; ++d) {
    float left = thinAt(p - ivec2(d, 0));
    if (left >= 0.0) {
      out_nearest = vec2(float(-d), left);
      return;
    }
    float right = thinAt(p + ivec2(d, 0));
    if (right >= 0.0) {
      out_nearest = vec2(float(d), right);
      return;
    }
  }
}

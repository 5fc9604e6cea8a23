#version 430 core
// GlLikelihood: non-maximum thinning of the gradient across the edge (direction quantised to
// 4 sectors), exactly the rule of the CPU chain (blort/imgproc/edges.cpp). Output texel (x,y)
// is ROI pixel (x,y): the orientation mod pi in radians, or -1 where there is no edge.
uniform sampler2D u_gradient;  // (gx, gy) over the padded region
uniform ivec2 u_offset;        // roi top-left minus padded top-left
uniform ivec2 u_padded;        // padded region size
uniform float u_threshold;     // min gradient magnitude

layout(location = 0) out float out_angle;

const float PI = 3.14159265358979;

float magnitudeAt(ivec2 p) {
  vec2 g = texelFetch(u_gradient, p, 0).xy;
  return sqrt(g.x * g.x + g.y * g.y);
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy) + u_offset;
  out_angle = -1.0;
  if (p.x < 1 || p.y < 1 || p.x >= u_padded.x - 1 || p.y >= u_padded.y - 1) return;
  vec2 g = texelFetch(u_gradient, p, 0).xy;
  float m = sqrt(g.x * g.x + g.y * g.y);
  if (m < u_threshold) return;
  float ax = abs(g.x), ay = abs(g.y);
  ivec2 step;
  if (ay <= 0.4142 * ax)
    step = ivec2(1, 0);
  else if (ax <= 0.4142 * ay)
    step = ivec2(0, 1);
  else if ((g.x > 0.0) == (g.y > 0.0))
    step = ivec2(1, 1);
  else
    step = ivec2(-1, 1);
  // n1 is the neighbour at -step, n2 at +step; >= on one side and > on the other keeps exactly
  // one pixel of a plateau (the same tie rule as the CPU chain).
  if (m < magnitudeAt(p - step) || m <= magnitudeAt(p + step)) return;
  float theta = atan(g.y, g.x);
  if (theta < 0.0) theta += PI;
  out_angle = theta >= PI ? 0.0 : theta;
}

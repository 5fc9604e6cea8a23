#version 430 core
// GlLikelihood: camera edge strength of the current coarseness, decay^distance up to
// levels + 0.5 px (as CpuLikelihood's lookup table), written over the ROI of a full-image
// texture whose other texels are cleared to "no edge". Output (strength, orientation).
uniform sampler2D u_distance;  // (distance px or -1, orientation), ROI coordinates
uniform ivec2 u_roi_origin;    // ROI top-left in the image
uniform float u_levels;
uniform float u_decay;

layout(location = 0) out vec2 out_edge;

void main() {
  vec2 e = texelFetch(u_distance, ivec2(gl_FragCoord.xy) - u_roi_origin, 0).xy;
  bool counts = e.x >= 0.0 && e.x <= u_levels + 0.5;
  out_edge = counts ? vec2(pow(u_decay, max(e.x, 0.0)), e.y) : vec2(0.0);
}

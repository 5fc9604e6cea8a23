#version 430 core
// GlLikelihood particle pass: per pixel of a particle's view, the model edge from the edge
// texture re-projected from the representative view (paper §4.1), matched against the camera
// edge at the same image position. Writes (m, n) = (s_m * s_c * Phi, s_m) with s_m in {0,1}.
// Branch-free and with two texel fetches per fragment: on llvmpipe this shader is the cost.
in vec3 v_representative;  // (u*z, v*z, z) of the surface point in the representative view
flat in ivec2 v_shift;     // image pixel minus atlas pixel for this instance's tile

uniform ivec4 u_model_roi;   // representative ROI (working pixels): x, y, width, height
uniform sampler2D u_model;   // (orientation or -1, depth, dx, dy); no edges on its outer ring
uniform sampler2D u_camera;  // (strength, orientation) over the full image, 0 outside the ROI
uniform ivec2 u_image;       // full-resolution image size
uniform float u_inv_scale;   // full-resolution pixels per working pixel
uniform vec2 u_bias;         // visibility tolerance: absolute (m) + relative to depth
uniform int u_view_corrected;  // 1: the edge's orientation as seen in this particle's view

layout(location = 0) out vec2 out_mn;

const float PI = 3.14159265358979;

void main() {
  vec3 q = v_representative;
  // Surface points project into the representative ROI; clamping lands stray ones on the
  // edge-free outer ring instead of testing bounds.
  ivec2 texel = clamp(ivec2(floor(q.xy / q.z + 0.5)) - u_model_roi.xy, ivec2(0),
                      u_model_roi.zw - 1);
  vec4 model = texelFetch(u_model, texel, 0);
  // Representative-view pixels per pixel of this view, from the quad's derivatives (uniform
  // control flow). Within a face the map between the views is a homography, so its inverse
  // (up to scale: the adjugate) carries the representative view's edge direction into this
  // view; orientation is mod pi, so neither the scale nor its sign matters.
  vec2 rep = q.xy / q.z;
  vec2 rep_dx = dFdx(rep), rep_dy = dFdy(rep);
  float orientation = model.x;
  if (u_view_corrected != 0) {
    vec2 along_rep = vec2(-sin(model.x), cos(model.x));  // the edge runs across its gradient
    vec2 along = vec2(rep_dy.y * along_rep.x - rep_dy.x * along_rep.y,
                      -rep_dx.y * along_rep.x + rep_dx.x * along_rep.y);
    if (dot(along, along) > 1e-20) {
      float a = atan(along.x, -along.y);  // the gradient (-along.y, along.x)
      orientation = a < 0.0 ? a + PI : a;
    }
  }
  // Shadow-map test: points hidden in the representative view carry no edge.
  bool edge = model.x >= 0.0 && abs(q.z - model.y) <= u_bias.x + u_bias.y * model.y;
  ivec2 pixel = ivec2(gl_FragCoord.xy) + v_shift + ivec2(model.zw);
  ivec2 c = ivec2(floor((vec2(pixel) + 0.5) * u_inv_scale));
  ivec2 inside = clamp(c, ivec2(0), u_image - 1);
  vec2 camera = texelFetch(u_camera, inside, 0).xy;
  float delta = abs(orientation - camera.y);
  delta = min(delta, PI - delta);  // orientation mod pi: fold into [0, pi/2]
  float m = c == inside ? camera.x * (1.0 - 2.0 / PI * delta) : 0.0;
  out_mn = edge ? vec2(m, 1.0) : vec2(0.0);
}

#version 430 core
// GlLikelihood: turns the thin edges of the representative view into the model's edge
// texture, texels (orientation or -1, representative depth, dx, dy). A particle can only pick
// up an edge where the representative view shows the surface, but the NMS puts about half of
// the silhouette pixels on the background side. Such an edge is attached to its surface
// neighbour across the edge (of the two NMS neighbours the one with depth, the nearer if both)
// and remembers the offset (dx, dy) back to where it was detected, so the camera is compared
// at the original position. A surface pixel's own edge wins over attached ones; among several
// attached ones the first in raster order of the 3x3 neighbourhood wins. The outer ring of
// texels carries no edge, so lookups may clamp to it.
uniform sampler2D u_thin;   // orientation or -1, ROI coordinates
uniform sampler2D u_depth;  // camera z of the representative render, 0 = background
uniform ivec2 u_size;       // ROI size

layout(location = 0) out vec4 out_texel;

bool inside(ivec2 p) { return all(greaterThanEqual(p, ivec2(0))) && all(lessThan(p, u_size)); }
float depthAt(ivec2 p) { return inside(p) ? texelFetch(u_depth, p, 0).r : 0.0; }
float thinAt(ivec2 p) { return inside(p) ? texelFetch(u_thin, p, 0).r : -1.0; }

// The NMS step direction of an orientation (same sectors as gll_nms.frag.glsl).
ivec2 nmsStep(float angle) {
  float gx = cos(angle), gy = sin(angle);
  float ax = abs(gx), ay = abs(gy);
  if (ay <= 0.4142 * ax) return ivec2(1, 0);
  if (ax <= 0.4142 * ay) return ivec2(0, 1);
  if ((gx > 0.0) == (gy > 0.0)) return ivec2(1, 1);
  return ivec2(-1, 1);
}

// Surface pixel a background edge pixel at p attaches to; p itself when there is none.
ivec2 attachTarget(ivec2 p, float angle) {
  ivec2 step = nmsStep(angle);
  float d1 = depthAt(p - step), d2 = depthAt(p + step);
  if (d1 > 0.0 && (d2 <= 0.0 || d1 <= d2)) return p - step;
  if (d2 > 0.0) return p + step;
  return p;
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  float depth = depthAt(p);
  out_texel = vec4(-1.0, depth, 0.0, 0.0);
  if (depth <= 0.0 || any(equal(p, ivec2(0))) || any(equal(p, u_size - 1))) return;
  float own = thinAt(p);
  if (own >= 0.0) {
    out_texel.x = own;
    return;
  }
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      ivec2 q = p + ivec2(dx, dy);
      float angle = thinAt(q);
      if ((dx == 0 && dy == 0) || angle < 0.0 || depthAt(q) > 0.0) continue;
      if (attachTarget(q, angle) == p) {
        out_texel = vec4(angle, depth, float(dx), float(dy));
        return;
      }
    }
}

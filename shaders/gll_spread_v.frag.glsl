#version 430 core
// GlLikelihood camera edge spreading, pass 2 of 2: the nearest thin edge pixel within R rows
// (smallest dx^2 + dy^2), its Euclidean distance quantised like EdgeImage::distance (quarter
// pixels), as spreadEdges() on the CPU computes it (blort::nearestSeeds, exact). Output
// (distance px, orientation), distance -1 beyond reach. The strength decay^distance is applied
// by the particle pass, so the coarse-to-fine schedule needs no new spreading.
uniform sampler2D u_rows;  // output of gll_spread_h
uniform ivec2 u_size;      // ROI size
uniform int u_reach;       // R

layout(location = 0) out vec2 out_edge;

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  int best = 1 << 30;
  float angle = 0.0;
  for (int dy = -u_reach; dy <= u_reach; ++dy) {
    int y = p.y + dy;
    if (y < 0 || y >= u_size.y) continue;
    vec2 row = texelFetch(u_rows, ivec2(p.x, y), 0).xy;
    if (row.x > 60000.0) continue;
    int dx = int(row.x);
    int d2 = dx * dx + dy * dy;
    if (d2 < best) {
      best = d2;
      angle = row.y;
    }
  }
  out_edge = vec2(-1.0, 0.0);
  if (best == 1 << 30) return;
  float distance = sqrt(float(best));
  if (distance > float(u_reach) + 0.5) return;
  out_edge = vec2(min(round(distance * 4.0), 254.0) / 4.0, angle);
}

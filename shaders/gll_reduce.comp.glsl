#version 430 core
// GlLikelihood: sums (m, n) over each tile of the particle atlas, one workgroup per tile with
// a shared-memory tree reduction, so only two floats per particle travel back to the CPU.
layout(local_size_x = 256) in;

uniform sampler2D u_atlas;  // RG32F (m, n) per pixel
uniform int u_first;        // score index of tile 0
uniform int u_columns;
uniform ivec2 u_tile;

layout(std430, binding = 1) writeonly buffer Scores { vec2 scores[]; };

shared vec2 partial[256];

void main() {
  int tile = int(gl_WorkGroupID.x);
  int lane = int(gl_LocalInvocationIndex);
  ivec2 origin = ivec2(tile % u_columns, tile / u_columns) * u_tile;
  int count = u_tile.x * u_tile.y;
  vec2 sum = vec2(0.0);
  for (int k = lane; k < count; k += 256)
    sum += texelFetch(u_atlas, origin + ivec2(k % u_tile.x, k / u_tile.x), 0).xy;
  partial[lane] = sum;
  barrier();
  for (int stride = 128; stride > 0; stride >>= 1) {
    if (lane < stride) partial[lane] += partial[lane + stride];
    barrier();
  }
  if (lane == 0) scores[u_first + tile] = partial[0];
}

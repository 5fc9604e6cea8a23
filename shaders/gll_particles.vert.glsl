#version 430 core
// GlLikelihood particle pass: instance i draws the mesh at pose i into tile i of the atlas.
// The tile maps working-camera pixel (u, v) to window (tile + u - origin + 0.5); clip
// distances keep each instance inside its tile, so all particles share one instanced draw.
layout(location = 0) in vec3 in_position;

layout(std430, binding = 0) readonly buffer Poses { mat4 camera_T_object[]; };

uniform int u_first;        // pose index of instance 0 (batches of a large evaluate)
uniform int u_columns;      // tiles per atlas row
uniform ivec2 u_tile;       // tile size (pixels)
uniform vec2 u_viewport;    // atlas size in use
uniform vec4 u_intrinsics;  // fx, fy, cx, cy of the working camera
uniform vec2 u_origin;      // top-left of the tiles' image region (working pixels)
uniform vec2 u_depth;       // clip z = u_depth.x * z + u_depth.y
uniform mat4 u_representative;  // working K * representative camera_T_object
uniform ivec2 u_region;     // u_origin as integers

out vec3 v_representative;  // the point in the representative view, (u*z, v*z, z)
flat out ivec2 v_shift;     // image pixel minus atlas pixel in this tile

void main() {
  vec4 c = camera_T_object[u_first + gl_InstanceID] * vec4(in_position, 1.0);
  ivec2 tile = ivec2(gl_InstanceID % u_columns, gl_InstanceID / u_columns) * u_tile;
  vec2 window_z = vec2(u_intrinsics.x * c.x, u_intrinsics.y * c.y) +
                  (u_intrinsics.zw + vec2(tile) + 0.5 - u_origin) * c.z;
  gl_Position = vec4(2.0 * window_z / u_viewport - c.z, u_depth.x * c.z + u_depth.y, c.z);
  // window - tile_min >= 0 and tile_max - window >= 0, multiplied by w = z (linear in clip).
  gl_ClipDistance[0] = window_z.x - float(tile.x) * c.z;
  gl_ClipDistance[1] = float(tile.x + u_tile.x) * c.z - window_z.x;
  gl_ClipDistance[2] = window_z.y - float(tile.y) * c.z;
  gl_ClipDistance[3] = float(tile.y + u_tile.y) * c.z - window_z.y;
  // Linear in the object point, so interpolating it is as exact as interpolating the point.
  v_representative = (u_representative * vec4(in_position, 1.0)).xyz;
  v_shift = u_region - tile;
}

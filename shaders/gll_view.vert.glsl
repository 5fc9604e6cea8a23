#version 430 core
// GlLikelihood representative view: the mesh at the representative pose in the working
// camera, over the object's ROI. Image pixel (u, v) maps to window (u - origin + 0.5), so
// framebuffer row 0 is ROI row 0 (the same mapping the particle pass uses).
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec2 in_uv;
layout(location = 2) in int in_face;
layout(location = 3) in vec3 in_normal;

uniform mat4 u_camera_T_object;
uniform vec4 u_intrinsics;  // fx, fy, cx, cy of the working camera
uniform vec2 u_origin;      // ROI top-left (working pixels)
uniform vec2 u_viewport;    // ROI size
uniform vec2 u_depth;       // clip z = u_depth.x * z + u_depth.y (perspective depth)

out float v_depth;
out vec2 v_uv;
flat out int v_face;
flat out vec3 v_normal;

void main() {
  vec4 c = u_camera_T_object * vec4(in_position, 1.0);
  vec2 window_z = vec2(u_intrinsics.x * c.x, u_intrinsics.y * c.y) +
                  (u_intrinsics.zw + 0.5 - u_origin) * c.z;  // window position times z
  gl_Position = vec4(2.0 * window_z / u_viewport - c.z, u_depth.x * c.z + u_depth.y, c.z);
  v_depth = c.z;
  v_uv = in_uv;
  v_face = in_face;
  v_normal = mat3(u_camera_T_object) * in_normal;
}

#version 430 core
// MeshRenderer: transforms per-corner vertices (object frame) into the camera (OpenCV axes)
// and clip space; passes metric depth, uv, face id and the camera-frame face normal on.
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec2 in_uv;
layout(location = 2) in int in_face;
layout(location = 3) in vec3 in_normal;

uniform mat4 u_camera_T_object;
uniform mat4 u_projection;

out float v_depth;
out vec2 v_uv;
flat out int v_face;
flat out vec3 v_normal;

void main() {
  vec4 p = u_camera_T_object * vec4(in_position, 1.0);
  v_depth = p.z;
  v_uv = in_uv;
  v_face = in_face;
  v_normal = mat3(u_camera_T_object) * in_normal;
  gl_Position = u_projection * p;
}

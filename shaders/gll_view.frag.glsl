#version 430 core
// GlLikelihood representative view: the shading of MeshRenderer (mesh.frag.glsl) -- texture on
// faces flagged for it, flat Lambert shading of a per-face grey elsewhere, so untextured or
// grazing faces give geometry edges -- plus metric depth for the edge texture's visibility test.
in float v_depth;
in vec2 v_uv;
flat in int v_face;
flat in vec3 v_normal;

layout(location = 0) out vec4 out_colour;
layout(location = 1) out float out_depth;

layout(std430, binding = 0) readonly buffer FaceUseTexture { uint face_use_texture[]; };

uniform sampler2D u_texture;
uniform vec3 u_light;  // unit vector towards the light, camera frame
uniform float u_ambient;
uniform bool u_light_textured;

// Must equal faceAlbedo() of mesh.frag.glsl so both backends see the same geometry edges.
float faceAlbedo(int face) { return 0.35 + 0.55 * fract(float(face) * 0.6180339887 + 0.1); }

void main() {
  float diffuse = max(dot(normalize(v_normal), u_light), 0.0);
  float shade = u_ambient + (1.0 - u_ambient) * diffuse;
  vec3 colour;
  if (face_use_texture[v_face] != 0u) {
    colour = texture(u_texture, v_uv).rgb;
    if (u_light_textured) colour *= shade;
  } else {
    colour = vec3(faceAlbedo(v_face) * shade);
  }
  out_colour = vec4(colour, 1.0);
  out_depth = v_depth;
}

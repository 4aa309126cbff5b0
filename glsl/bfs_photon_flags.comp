// bfs_photon_flags: every photon element against the reach (box grown by r) of both children of its
// node; a child without queries reaches nothing. Two flags and a segment head per element.
// Twin: level::photon_flags.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Nodes { uint nodes[]; };
layout(std430, binding = 1) readonly buffer SplitCounts { uint split_counts[]; };
// Photon elements: position xyz and the photon's index (w, as bits).
layout(std430, binding = 2) readonly buffer PhotonElements { vec4 pe[]; };
layout(std430, binding = 3) readonly buffer PhotonNodes { uint pn[]; };
// Boxes of 6 floats (min xyz, max xyz), read as three vec2 (each box starts 8-byte aligned).
layout(std430, binding = 4) readonly buffer Boxes { vec2 boxes[]; };
layout(std430, binding = 5) writeonly buffer LeftFlags { uint fl[]; };
layout(std430, binding = 6) writeonly buffer RightFlags { uint fr[]; };
layout(std430, binding = 7) writeonly buffer Heads { uint heads[]; };

uint reach(uint child, uint count, vec3 p, float r) {
    if (count == 0u) {
        return 0u;
    }
    uint c = child * 3u;
    vec2 a = boxes[c];
    vec2 b = boxes[c + 1u];
    vec2 d = boxes[c + 2u];
    vec3 lo = vec3(a, b.x);
    vec3 hi = vec3(b.y, d);
    return in_reach(lo, hi, r, p) ? 1u : 0u;
}

void main() {
    uint j = element_index();
    if (j >= params.n) {
        return;
    }
    uint id = pn[j];
    uint base = id * NODE_WORDS;
    uint q_cnt = nodes[base + N_Q_CNT];
    uint left_count = split_counts[id];
    vec3 p = pe[j].xyz;
    float r = uintBitsToFloat(params.radius_bits);
    fl[j] = reach(2u * id, left_count, p, r);
    fr[j] = reach(2u * id + 1u, q_cnt - left_count, p, r);
    heads[j] = j == nodes[base + N_P_OFF] ? 1u : 0u;
}

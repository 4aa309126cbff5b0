// bfs_split: the split plane of every node (midpoint of its box's longest axis), a left flag and a
// segment head per query element. Twin: level::split.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Nodes { uint nodes[]; };
layout(std430, binding = 1) readonly buffer QueryElements { uint qe[]; };
layout(std430, binding = 2) readonly buffer QueryNodes { uint qn[]; };
layout(std430, binding = 3) writeonly buffer Flags { uint flags[]; };
layout(std430, binding = 4) writeonly buffer Heads { uint heads[]; };

void main() {
    uint i = element_index();
    if (i >= params.n) {
        return;
    }
    uint base = qn[i] * NODE_WORDS;
    bool left = true;
    if ((params.mode & MODE_ROOT) == 0u) {
        vec3 lo = RECORD_VEC3(nodes, base + N_MIN);
        vec3 hi = RECORD_VEC3(nodes, base + N_MAX);
        float extent;
        uint axis = longest_axis(lo, hi, extent);
        left = goes_left(uintBitsToFloat(qe[i * 4u + axis]), lo[axis], hi[axis]);
    }
    flags[i] = left ? 1u : 0u;
    heads[i] = i == nodes[base + N_Q_OFF] ? 1u : 0u;
}

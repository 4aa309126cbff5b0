// compact_scatter: stream compaction's last stage: every element whose flag is set writes its
// index to out[offsets[i]] (offsets = exclusive scan of the flags); the last invocation writes the count.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Flags { uint flags[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 2) writeonly buffer Indices { uint indices[]; };
layout(std430, binding = 3) writeonly buffer Count { uint count[]; };

void main() {
    uint i = group_index() * WG + gl_LocalInvocationID.x;
    if (params.n == 0u) {
        if (i == 0u) {
            count[0] = 0u;
        }
        return;
    }
    if (i >= params.n) {
        return;
    }
    bool keep = flags[i] != 0u;
    if (keep && offsets[i] < params.n) {
        indices[offsets[i]] = i; // offsets past n (not a scan of 0/1 flags): no write out of range
    }
    if (i == params.n - 1u) {
        count[0] = offsets[i] + (keep ? 1u : 0u);
    }
}

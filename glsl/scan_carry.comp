// scan_carry: between the chunks of a scan longer than one binding, the carry into the next chunk:
// carry[0] = output[n - 1] + (exclusive ? input[n - 1] : 0), the scan of everything up to the end of
// this chunk (whose top level started from the old carry). One invocation.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Input { uint values[]; };
layout(std430, binding = 1) readonly buffer Output { uint result[]; };
layout(std430, binding = 2) buffer Carry { uint carry[]; };

void main() {
    if (group_index() != 0u || gl_LocalInvocationID.x != 0u || params.n == 0u) {
        return;
    }
    uint last = params.n - 1u;
    carry[0] = result[last] + (params.mode != 0u ? 0u : values[last]);
}

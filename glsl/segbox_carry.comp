// segbox_carry: between the chunks of a box reduction longer than one binding, the carry into the
// next chunk: the box of the segment open at this chunk's end, which the chunk's level-0 downsweep
// wrote (so far) at out[segment of its last element] (6 words), as an 8-word box. One invocation.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segbox.glsl"

layout(local_size_x_id = 0) in;
// The chunk's range of the inclusive scan of the flags, and the flag of the reduction's element 0.
layout(std430, binding = 0) readonly buffer SegmentIds { uint ids[]; };
layout(std430, binding = 1) readonly buffer Origin { uint origin; };
layout(std430, binding = 2) readonly buffer Boxes { uint boxes[]; };
layout(std430, binding = 3) writeonly buffer Carry { uint carry[]; };

void main() {
    if (group_index() != 0u || gl_LocalInvocationID.x != 0u || params.n == 0u) {
        return;
    }
    uint segment = ids[params.n - 1u] - (origin != 0u ? 1u : 0u);
    for (uint k = 0u; k < 3u; ++k) {
        carry[k] = boxes[segment * 6u + k];
        carry[4u + k] = boxes[segment * 6u + 3u + k];
    }
    carry[3] = 0u;
    carry[7] = 0u;
}

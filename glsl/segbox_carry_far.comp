// segbox_carry_far: segbox_carry reading the output through its device address (binding 2 holds
// the address and the output's length in boxes), for reductions whose output exceeds one binding.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
#include "segbox.glsl"

layout(local_size_x_id = 0) in;
layout(buffer_reference, std430, buffer_reference_align = 4) readonly buffer Words { uint w[]; };
layout(std430, binding = 0) readonly buffer SegmentIds { uint ids[]; };
layout(std430, binding = 1) readonly buffer Origin { uint origin; };
layout(std430, binding = 2) readonly buffer Target { uvec2 address; uint capacity; } target;
layout(std430, binding = 3) writeonly buffer Carry { uint carry[]; };

void main() {
    if (group_index() != 0u || gl_LocalInvocationID.x != 0u || params.n == 0u) {
        return;
    }
    uint segment = min(ids[params.n - 1u] - (origin != 0u ? 1u : 0u), target.capacity - 1u);
    Words boxes = Words(target.address);
    for (uint k = 0u; k < 3u; ++k) {
        carry[k] = boxes.w[segment * 6u + k];
        carry[4u + k] = boxes.w[segment * 6u + 3u + k];
    }
    carry[3] = 0u;
    carry[7] = 0u;
}

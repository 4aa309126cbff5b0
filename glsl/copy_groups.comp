// copy_groups: output[i] = input[i] for n u32 elements, moved as uvec4 groups strided across the
// workgroup like the scan kernels' loads. Not part of any algorithm: the bandwidth a compute
// shader reaches on the device, beside vkCmdCopyBuffer (`simppm bench-kernels`).
#version 450
#extension GL_GOOGLE_include_directive : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Input { uvec4 values[]; };
layout(std430, binding = 1) writeonly buffer Output { uvec4 result[]; };

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    for (uint k = 0u; k < ITEMS / 4u; ++k) {
        uint q = g * (tile / 4u) + k * WG + gl_LocalInvocationID.x;
        if (q * 4u < params.n) {
            result[q] = values[q];
        }
    }
}

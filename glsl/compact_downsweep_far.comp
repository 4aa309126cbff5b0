// compact_downsweep_far: compact_downsweep for one chunk of a compaction longer than one binding:
// the indices go to the whole output through its device address (where a chunk's kept indices
// land depends on the flags before it, so no binding range can be cut for them when recording),
// the chunk's indices start at params.stride (the chunk's first element), and the count written
// is the running total after the chunk: the next chunk's carry.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(buffer_reference, std430, buffer_reference_align = 4) writeonly buffer Words { uint w[]; };
layout(std430, binding = 0) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
// The output: its device address and its length in words.
layout(std430, binding = 2) readonly buffer Target { uvec2 address; uint capacity; } target;
layout(std430, binding = 3) writeonly buffer Count { uint count[]; };

void keep(uint position, uint index) {
    if (position < target.capacity) {
        Words(target.address).w[position] = index;
    }
}

#include "compact.glsl"

void main() {
    compact_tile(params.stride);
}

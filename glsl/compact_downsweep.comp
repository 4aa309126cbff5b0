// compact_downsweep: stream compaction fused into the scan's last level: each tile of WG*ITEMS
// flags (0 or 1) is scanned as scan_downsweep does (its offset from the level above), and every
// set flag writes its index to indices[offset] straight away, so the offsets are never stored
// and read back; the invocation holding element n - 1 writes the count.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 2) writeonly buffer Indices { uint indices[]; };
layout(std430, binding = 3) writeonly buffer Count { uint count[]; };

void keep(uint position, uint index) {
    // Within n always for 0/1 flags; other flags give garbage, never a write out of range.
    if (position < params.n) {
        indices[position] = index;
    }
}

#include "compact.glsl"

void main() {
    compact_tile(0u);
}

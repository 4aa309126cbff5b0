//! CPU twins of the GLSL kernels (`glsl/`): same buffers in the same order,
//! looping over workgroups as the GPU does, so every buffer, intermediate
//! ones included, can be compared with the GPU's bit for bit.
//!
//! A twin has the signature [`Twin`]: the workgroup size, the number of
//! workgroups, the push-constant words and the buffers as u32 words, in
//! binding order.

/// The signature of every CPU twin.
pub type Twin = fn(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]);

/// How a kernel is launched on `n` elements: its buffers' lengths in words
/// (binding order), its push constants (the `groups_x` word, if any, is
/// filled in by whoever lays out the grid) and its workgroup count.
#[derive(Clone, Debug)]
pub struct Launch {
    /// Buffer lengths in u32 words, in binding order.
    pub buffer_words: Vec<usize>,
    /// Push-constant words.
    pub push: Vec<u32>,
    /// Workgroups.
    pub groups: u32,
    /// Makes arbitrary buffer contents valid input (e.g. offsets that must
    /// be the scan of flags), given the kernel's tile; tests that fill
    /// buffers at random call it.
    pub prepare: fn(&mut [Vec<u32>], u32),
}

/// A [`Launch::prepare`] for kernels that accept any contents.
pub fn any_input(_: &mut [Vec<u32>], _tile: u32) {}

/// The launch of one level of the scan kernels for `n` elements with tiles
/// of `wg`; `inclusive` selects the downsweep's flavour.
pub fn scan_reduce_launch(n: u32, wg: u32) -> Launch {
    let groups = n.div_ceil(wg);
    Launch {
        buffer_words: vec![n as usize, groups as usize],
        push: vec![n, 0, 0, 0],
        groups,
        prepare: any_input,
    }
}

/// See [`scan_reduce_launch`].
pub fn scan_downsweep_launch(n: u32, wg: u32, inclusive: bool) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    Launch {
        buffer_words: vec![n as usize, groups as usize, n as usize],
        push: vec![n, u32::from(inclusive), 0, 0],
        groups,
        prepare: any_input,
    }
}

/// Push constants of the scan-family kernels (`glsl/common/scan.glsl`):
/// `[n, mode, groups_x, stride]`.
pub mod scan {
    /// Elements in this level.
    pub const N: usize = 0;
    /// Kernel flavour: 1 inclusive / 0 exclusive for the scans, an output
    /// mode for the segmented kernels.
    pub const INCLUSIVE: usize = 1;
    /// Workgroups per row of the 2-D grid (not used by the twins).
    pub const GROUPS_X: usize = 2;
    /// Words per input point of the box kernels (0: 6-word boxes).
    pub const STRIDE: usize = 3;
    /// Push-constant words.
    pub const WORDS: u32 = 4;
}

/// `scan_reduce.comp`: buffers `[values, partials]`;
/// `partials[g] = Σ values[g·WG .. min(n, g·WG + WG)]` (wrapping).
pub fn scan_reduce(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let wg = wg as usize;
    let (values, rest) = buffers.split_at_mut(1);
    let (values, partials) = (&values[0], &mut rest[0]);
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let end = (g * wg + wg).min(n);
        partials[g] = values[g * wg..end].iter().fold(0u32, |a, &v| a.wrapping_add(v));
    }
}

/// `scan_downsweep.comp`: buffers `[values, offsets, output]`;
/// `output[i] = offsets[g] + Σ values[g·WG ..= i]` (inclusive) or `..< i`.
pub fn scan_downsweep(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let inclusive = push[scan::INCLUSIVE] != 0;
    let wg = wg as usize;
    let (inputs, output) = buffers.split_at_mut(2);
    let (values, offsets, output) = (&inputs[0], &inputs[1], &mut output[0]);
    for g in 0..groups as usize {
        if g * wg >= n.max(1) {
            continue;
        }
        let mut running = offsets[g];
        for i in g * wg..(g * wg + wg).min(n) {
            let before = running;
            running = running.wrapping_add(values[i]);
            output[i] = if inclusive { running } else { before };
        }
    }
}

/// `scan_carry.comp`: buffers `[values, output, carry]`: the carry into the
/// next chunk of a scan longer than one binding, `output[n-1]` plus (for an
/// exclusive scan) `values[n-1]`.
pub fn scan_carry(_wg: u32, _groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    if n == 0 {
        return;
    }
    let inclusive = push[scan::INCLUSIVE] != 0;
    let add = if inclusive { 0 } else { buffers[0][n - 1] };
    buffers[2][0] = buffers[1][n - 1].wrapping_add(add);
}

/// Launch of [`scan_carry`] on a chunk of `n` elements.
pub fn scan_carry_launch(n: u32, inclusive: bool) -> Launch {
    Launch {
        buffer_words: vec![n.max(1) as usize, n.max(1) as usize, 1],
        push: vec![n, u32::from(inclusive), 0, 0],
        groups: 1,
        prepare: any_input,
    }
}

/// `copy_groups.comp`: buffers `[input, output]`; the first `n` words copied
/// (the bandwidth probe of `simppm bench-kernels`).
pub fn copy_groups(_wg: u32, _groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let (input, output) = buffers.split_at_mut(1);
    output[0][..n].copy_from_slice(&input[0][..n]);
}

/// Launch of [`copy_groups`] on `n` words with tiles of `wg`.
pub fn copy_groups_launch(n: u32, wg: u32) -> Launch {
    Launch {
        buffer_words: vec![n as usize, n as usize],
        push: vec![n, 0, 0, 0],
        groups: n.div_ceil(wg),
        prepare: any_input,
    }
}

/// The levels of a device-wide scan of `n` elements with tiles of `wg`:
/// `[n, ⌈n/wg⌉, ⌈n/wg²⌉, …]` down to the first level that fits one tile.
/// Shared by the Vulkan drivers and the twin schedules ([`scan_device`],
/// [`segscan_device`], [`segbox_device`]), so both run the same levels.
pub fn scan_levels(n: u32, wg: u32) -> Vec<u32> {
    let mut levels = vec![n];
    while *levels.last().unwrap_or(&0) > wg {
        let last = *levels.last().unwrap_or(&0);
        levels.push(last.div_ceil(wg));
    }
    levels
}

/// The whole device-wide scan on the CPU, by the same schedule and twins as
/// the GPU: reduce every level, then downsweep from the top. Returns the
/// output and the per-level scanned partials (for intermediate comparisons).
pub fn scan_device(values: &[u32], wg: u32, inclusive: bool) -> (Vec<u32>, Vec<Vec<u32>>) {
    let n = values.len() as u32;
    let levels = scan_levels(n, wg);
    // sums[j] holds level j's values (level 0: the input).
    let mut sums: Vec<Vec<u32>> = vec![values.to_vec()];
    for j in 1..levels.len() {
        let mut bufs = vec![std::mem::take(&mut sums[j - 1]), vec![0u32; levels[j] as usize]];
        scan_reduce(wg, levels[j], &[levels[j - 1], 0, 0, 0], &mut bufs);
        sums[j - 1] = std::mem::take(&mut bufs[0]);
        sums.push(std::mem::take(&mut bufs[1]));
    }
    // Downsweep from the top: scanned[j] = exclusive scan of level j.
    let top = levels.len() - 1;
    let mut offsets = vec![0u32];
    let mut scanned = vec![Vec::new(); levels.len()];
    for j in (0..=top).rev() {
        let groups = levels[j].div_ceil(wg).max(1);
        let incl = j == 0 && inclusive;
        let mut bufs = vec![
            std::mem::take(&mut sums[j]),
            std::mem::take(&mut offsets),
            vec![0u32; levels[j] as usize],
        ];
        scan_downsweep(wg, groups, &[levels[j], u32::from(incl), 0, 0], &mut bufs);
        scanned[j] = std::mem::take(&mut bufs[2]);
        offsets = scanned[j].clone();
    }
    let out = std::mem::take(&mut scanned[0]);
    (out, scanned)
}

/// The sequential oracle: a plain loop.
pub fn scan_sequential(values: &[u32], inclusive: bool) -> Vec<u32> {
    running_sums(values, std::iter::repeat(false), inclusive)
}

/// Running sums restarting at every head: the loop both sequential oracles share.
fn running_sums(values: &[u32], heads: impl Iterator<Item = bool>, inclusive: bool) -> Vec<u32> {
    let mut running = 0u32;
    values
        .iter()
        .zip(heads)
        .map(|(&v, head)| {
            if head {
                running = 0;
            }
            let before = running;
            running = running.wrapping_add(v);
            if inclusive {
                running
            } else {
                before
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_scan_twin_matches_the_sequential_loop() {
        for n in [0u32, 1, 7, 255, 256, 257, 65536, 65537, 300_000] {
            let values: Vec<u32> = (0..n).map(|i| i.wrapping_mul(2_654_435_761) >> 7).collect();
            for inclusive in [false, true] {
                let (out, _) = scan_device(&values, 256, inclusive);
                assert_eq!(out, scan_sequential(&values, inclusive), "n = {n}");
            }
        }
        // iota: exclusive scan gives the triangular numbers.
        let iota: Vec<u32> = (0..1000).collect();
        let (out, _) = scan_device(&iota, 64, false);
        assert!(out
            .iter()
            .enumerate()
            .all(|(i, &v)| v as usize == i * i.saturating_sub(1) / 2));
    }
}

/// Output modes of the segmented downsweep (push word `INCLUSIVE`).
pub mod segscan {
    /// Sum of the segment's values before the element.
    pub const EXCLUSIVE: u32 = 0;
    /// Sum of the segment's values up to and including the element.
    pub const INCLUSIVE: u32 = 1;
    /// Value part of the monoid product of all earlier elements (the carry
    /// into the next level down).
    pub const CARRY: u32 = 2;
}

/// The segmented-scan monoid on (head flag, value): associative, not commutative.
#[inline]
pub fn segmented_combine(a: (u32, u32), b: (u32, u32)) -> (u32, u32) {
    (a.0 | b.0, if b.0 != 0 { b.1 } else { a.1.wrapping_add(b.1) })
}

/// `segscan_local.comp`: buffers `[values, flags, output, out_values,
/// out_flags, open]`: each tile scanned as if it started a segment, its
/// product, and how far the segment open at its start reaches into it.
pub fn segscan_local(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let mode = push[scan::INCLUSIVE];
    let wg = wg as usize;
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (values, flags) = (&inputs[0], &inputs[1]);
    let [output, out_values, out_flags, open] = outputs else {
        panic!("segscan_local binds six buffers");
    };
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let tile = g * wg..(g * wg + wg).min(n);
        let mut local = (0u32, 0u32);
        let mut first_head = None;
        for i in tile.clone() {
            let before = local.1;
            let head = u32::from(flags[i] != 0);
            if head != 0 && first_head.is_none() {
                first_head = Some(i - tile.start);
            }
            local = segmented_combine(local, (head, values[i]));
            output[i] = match mode {
                segscan::INCLUSIVE => local.1,
                segscan::EXCLUSIVE => local.1.wrapping_sub(values[i]),
                _ => before,
            };
        }
        out_values[g] = local.1;
        out_flags[g] = local.0;
        let count = tile.len();
        let reach = first_head.map_or(count, |h| h + usize::from(mode == segscan::CARRY));
        open[g] = reach.min(count) as u32;
    }
}

/// `segscan_fixup.comp`: buffers `[carries, open, output]`: the carry into
/// each tile added to its first `open[g]` outputs.
pub fn segscan_fixup(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let wg = wg as usize;
    let (inputs, output) = buffers.split_at_mut(2);
    let (carries, open) = (&inputs[0], &inputs[1]);
    let output = &mut output[0];
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let reach = (g * wg + (open[g] as usize).min(wg)).min(n);
        for o in &mut output[g * wg..reach] {
            *o = o.wrapping_add(carries[g]);
        }
    }
}

/// Launch of one level of [`segscan_local`] in `mode`.
pub fn segscan_local_launch(n: u32, wg: u32, mode: u32) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    let g = n.div_ceil(wg) as usize;
    Launch {
        buffer_words: vec![n as usize, n as usize, n as usize, g, g, g],
        push: vec![n, mode, 0, 0],
        groups,
        prepare: any_input,
    }
}

/// Launch of one level of [`segscan_fixup`].
pub fn segscan_fixup_launch(n: u32, wg: u32) -> Launch {
    let groups = n.div_ceil(wg);
    Launch {
        buffer_words: vec![groups as usize, groups as usize, n as usize],
        push: vec![n, 0, 0, 0],
        groups,
        prepare: any_input,
    }
}

/// The whole device-wide segmented scan on the CPU by the GPU's schedule
/// (the levels of [`scan_levels`]): every level scanned tile by tile on the
/// way up, then fixed up from the top down with the carries of the level
/// above (the top level with `carry`, the carry into a chunk). Returns the
/// output and every level's final (carry-mode above level 0) output.
pub fn segscan_device(values: &[u32], flags: &[u32], wg: u32, mode: u32) -> (Vec<u32>, Vec<Vec<u32>>) {
    segscan_device_from(values, flags, wg, mode, 0)
}

/// [`segscan_device`] continuing a segment open before element 0 with `carry`.
pub fn segscan_device_from(
    values: &[u32],
    flags: &[u32],
    wg: u32,
    mode: u32,
    carry: u32,
) -> (Vec<u32>, Vec<Vec<u32>>) {
    let n = values.len() as u32;
    let levels = scan_levels(n, wg);
    let mut vals: Vec<Vec<u32>> = vec![values.to_vec()];
    let mut flgs: Vec<Vec<u32>> = vec![flags.to_vec()];
    let mut outs: Vec<Vec<u32>> = Vec::new();
    let mut opens: Vec<Vec<u32>> = Vec::new();
    for j in 0..levels.len() {
        let len = levels[j] as usize;
        let tiles = len.div_ceil(wg as usize);
        let m = if j == 0 { mode } else { segscan::CARRY };
        let mut bufs = vec![
            std::mem::take(&mut vals[j]),
            std::mem::take(&mut flgs[j]),
            vec![0u32; len],
            vec![0u32; tiles],
            vec![0u32; tiles],
            vec![0u32; tiles],
        ];
        segscan_local(
            wg,
            levels[j].div_ceil(wg).max(1),
            &[levels[j], m, 0, 0],
            &mut bufs,
        );
        opens.push(bufs.pop().unwrap_or_default());
        let (tile_flags, tile_values) = (bufs.pop().unwrap_or_default(), bufs.pop().unwrap_or_default());
        outs.push(bufs.pop().unwrap_or_default());
        flgs[j] = bufs.pop().unwrap_or_default();
        vals[j] = bufs.pop().unwrap_or_default();
        if j + 1 < levels.len() {
            vals.push(tile_values);
            flgs.push(tile_flags);
        }
    }
    let top = levels.len() - 1;
    let mut carries = vec![carry];
    for j in (0..levels.len()).rev() {
        if j < top || carry != 0 {
            let mut bufs = vec![
                std::mem::take(&mut carries),
                std::mem::take(&mut opens[j]),
                std::mem::take(&mut outs[j]),
            ];
            segscan_fixup(wg, levels[j].div_ceil(wg), &[levels[j], 0, 0, 0], &mut bufs);
            outs[j] = bufs.pop().unwrap_or_default();
        }
        carries = outs[j].clone();
    }
    let out = std::mem::take(&mut outs[0]);
    (out, outs)
}

/// The sequential oracle of the segmented scan.
pub fn segscan_sequential(values: &[u32], flags: &[u32], inclusive: bool) -> Vec<u32> {
    running_sums(values, flags.iter().map(|&f| f != 0), inclusive)
}

#[cfg(test)]
mod segscan_tests {
    use super::*;

    #[test]
    fn device_segmented_scan_twin_matches_the_sequential_loop() {
        let mut s = 7u32;
        let mut rnd = move || {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            s >> 8
        };
        for n in [0u32, 1, 5, 255, 256, 257, 4097, 70_000] {
            for density in [0u32, 1, 50, 1000] {
                let values: Vec<u32> = (0..n).map(|_| rnd()).collect();
                let flags: Vec<u32> = (0..n)
                    .map(|_| u32::from(density > 0 && rnd() % density == 0))
                    .collect();
                for (mode, inclusive) in [(segscan::EXCLUSIVE, false), (segscan::INCLUSIVE, true)] {
                    let (out, _) = segscan_device(&values, &flags, 64, mode);
                    assert_eq!(
                        out,
                        segscan_sequential(&values, &flags, inclusive),
                        "n={n} density={density}"
                    );
                    // Continuing an open segment (a later chunk): as if an
                    // element of value `carry` started the segment before.
                    let carry = 0x9e37_79b9;
                    let (out, _) = segscan_device_from(&values, &flags, 64, mode, carry);
                    let with: Vec<u32> = std::iter::once(carry).chain(values.iter().copied()).collect();
                    let heads: Vec<u32> = std::iter::once(1).chain(flags.iter().copied()).collect();
                    let mut oracle = segscan_sequential(&with, &heads, inclusive);
                    oracle.remove(0);
                    assert_eq!(out, oracle, "n={n} density={density} from a carry");
                }
            }
        }
    }
}

/// `compact_scatter.comp`: buffers `[flags, offsets, indices, count]`; every
/// flagged element writes its index to `indices[offsets[i]]` (offsets: the
/// exclusive scan of the flags as 0/1), and `count[0]` the number kept.
pub fn compact_scatter(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let wg = wg as usize;
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (flags, offsets) = (&inputs[0], &inputs[1]);
    let (indices, count) = outputs.split_at_mut(1);
    if n == 0 {
        count[0][0] = 0;
        return;
    }
    for g in 0..groups as usize {
        for i in g * wg..(g * wg + wg).min(n) {
            let keep = flags[i] != 0;
            if keep && (offsets[i] as usize) < n {
                indices[0][offsets[i] as usize] = i as u32;
            }
            if i == n - 1 {
                count[0][0] = offsets[i].wrapping_add(u32::from(keep));
            }
        }
    }
}

/// `compact_downsweep.comp`: buffers `[flags, offsets, indices, count]`;
/// the scan downsweep of the flags (0 or 1) from the tile offsets of the
/// level above, each set flag writing its index at its offset (never past
/// `n`), and at the last tile the count (its offset plus its flags).
pub fn compact_downsweep(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N];
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (indices, count) = outputs.split_at_mut(1);
    compact_tiles(
        wg,
        groups,
        n,
        0,
        n,
        &inputs[0],
        &inputs[1],
        &mut indices[0],
        &mut count[0],
    );
}

/// `compact_downsweep_far.comp`: buffers `[flags, offsets, target, count,
/// indices]`, where `target` holds the device address of `indices` (not
/// read here) and its length in words (word 2): one chunk of a compaction
/// past one binding, its indices starting at push word `STRIDE`.
pub fn compact_downsweep_far(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N];
    let base = push[scan::STRIDE];
    let capacity = buffers[2][2];
    let (inputs, outputs) = buffers.split_at_mut(3);
    let (count, indices) = outputs.split_at_mut(1);
    compact_tiles(
        wg,
        groups,
        n,
        base,
        capacity,
        &inputs[0],
        &inputs[1],
        &mut indices[0],
        &mut count[0],
    );
}

/// The tiles of the fused compaction kernels: kept element i goes to
/// `indices[position]` as `base + i` when the position is below `capacity`.
#[allow(clippy::too_many_arguments)]
fn compact_tiles(
    wg: u32,
    groups: u32,
    n: u32,
    base: u32,
    capacity: u32,
    flags: &[u32],
    offsets: &[u32],
    indices: &mut [u32],
    count: &mut [u32],
) {
    let (n, wg) = (n as usize, wg as usize);
    for g in 0..groups as usize {
        if g * wg >= n.max(1) {
            continue;
        }
        let mut running = offsets[g];
        for (i, &f) in flags.iter().enumerate().take((g * wg + wg).min(n)).skip(g * wg) {
            if f != 0 && running < capacity {
                indices[running as usize] = base.wrapping_add(i as u32);
            }
            running = running.wrapping_add(f);
        }
        if n == 0 || (g * wg + wg) >= n {
            count[0] = running;
        }
    }
}

/// Launch of [`compact_downsweep`] on `n` flags: one level (offsets zero).
pub fn compact_downsweep_launch(n: u32, wg: u32) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    Launch {
        buffer_words: vec![n as usize, groups as usize, n.max(1) as usize, 1],
        push: vec![n, 0, 0, 0],
        groups,
        prepare: |buffers, tile| {
            for f in buffers[0].iter_mut() {
                *f = u32::from(*f % 3 == 0);
            }
            // Tile offsets consistent with the flags: the exclusive scan of the tile counts.
            let sums: Vec<u32> = buffers[0]
                .chunks(tile.max(1) as usize)
                .map(|c| c.iter().sum())
                .collect();
            let scanned = scan_sequential(&sums, false);
            for (o, s) in buffers[1]
                .iter_mut()
                .zip(scanned.iter().chain(std::iter::repeat(&0)))
            {
                *o = *s;
            }
        },
    }
}

/// Launch of [`compact_scatter`] on `n` flags; `prepare` makes the offsets
/// the exclusive scan of the flags, as the compaction driver does.
pub fn compact_scatter_launch(n: u32, wg: u32) -> Launch {
    Launch {
        buffer_words: vec![n as usize, n as usize, n.max(1) as usize, 1],
        push: vec![n, 0, 0, 0],
        groups: n.div_ceil(wg).max(1),
        prepare: |buffers, _| {
            let flags: Vec<u32> = buffers[0].iter().map(|&f| u32::from(f != 0)).collect();
            buffers[1] = scan_sequential(&flags, false);
        },
    }
}

/// The sequential oracle of stream compaction: the indices of the flagged elements.
pub fn compact_sequential(flags: &[u32]) -> Vec<u32> {
    (0..flags.len() as u32)
        .filter(|&i| flags[i as usize] != 0)
        .collect()
}

/// Output modes of the segmented box downsweep.
pub mod segbox {
    /// Level 0: the box of every segment, at `out[segment]`.
    pub const SEGMENTS: u32 = 0;
    /// Levels above: the box of the product of all earlier elements.
    pub const CARRY: u32 = 1;
    /// Mode bit of both box kernels: the range is a later chunk of a
    /// reduction longer than one binding, so its element 0 continues the
    /// segment open at the previous chunk's end.
    pub const CONTINUED: u32 = 2;

    /// Element `i`'s head flag in a range launched with `mode`.
    pub fn head(flag: u32, i: usize, mode: u32) -> u32 {
        u32::from(flag != 0 || (i == 0 && mode & CONTINUED == 0))
    }
}

/// An axis-aligned box as the GPU stores it: min xyz, max xyz.
pub type Box6 = [f32; 6];

/// The empty box, identity of the box monoid.
pub const EMPTY_BOX: Box6 = [
    f32::INFINITY,
    f32::INFINITY,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NEG_INFINITY,
    f32::NEG_INFINITY,
];

#[inline]
fn min_of(a: f32, b: f32) -> f32 {
    if b < a {
        b
    } else {
        a
    }
}

#[inline]
fn max_of(a: f32, b: f32) -> f32 {
    if b > a {
        b
    } else {
        a
    }
}

/// Union of boxes, with the GPU's comparison order (bit-exact twin).
#[inline]
pub fn box_union(a: &Box6, b: &Box6) -> Box6 {
    [
        min_of(a[0], b[0]),
        min_of(a[1], b[1]),
        min_of(a[2], b[2]),
        max_of(a[3], b[3]),
        max_of(a[4], b[4]),
        max_of(a[5], b[5]),
    ]
}

/// The (flag, box) monoid.
#[inline]
pub fn box_combine(a: (u32, Box6), b: (u32, Box6)) -> (u32, Box6) {
    (a.0 | b.0, if b.0 != 0 { b.1 } else { box_union(&a.1, &b.1) })
}

/// Words per box between the levels of the box reduction: `[lo.xyz, 0,
/// hi.xyz, 0]`, two 16-byte groups.
pub const BOX_WORDS: usize = 8;

/// Element `i` of a box-kernel input: a point of `stride` words (xyz first)
/// or, with `stride` 0, an 8-word box.
fn box_at(words: &[u32], i: usize, stride: usize) -> Box6 {
    let f = |k: usize| f32::from_bits(words[k]);
    if stride == 0 {
        let s = i * BOX_WORDS;
        [f(s), f(s + 1), f(s + 2), f(s + 4), f(s + 5), f(s + 6)]
    } else {
        let s = i * stride;
        [f(s), f(s + 1), f(s + 2), f(s), f(s + 1), f(s + 2)]
    }
}

/// Segment box `k` of the reduction's output (6 words each).
fn segment_box_at(words: &[u32], k: usize) -> Box6 {
    let f = |j: usize| f32::from_bits(words[k * 6 + j]);
    [f(0), f(1), f(2), f(3), f(4), f(5)]
}

fn store_segment_box(words: &mut [u32], at: usize, b: &Box6) {
    for k in 0..6 {
        words[at * 6 + k] = b[k].to_bits();
    }
}

fn store_box(words: &mut [u32], at: usize, b: &Box6) {
    let w = &mut words[at * BOX_WORDS..(at + 1) * BOX_WORDS];
    for k in 0..3 {
        w[k] = b[k].to_bits();
        w[4 + k] = b[3 + k].to_bits();
    }
    w[3] = 0;
    w[7] = 0;
}

/// `segbox_reduce.comp`: buffers `[points, flags, out_boxes, out_flags]`;
/// element 0 starts a segment unless the mode has [`segbox::CONTINUED`].
pub fn segbox_reduce(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let mode = push[scan::INCLUSIVE];
    let stride = push[scan::STRIDE] as usize;
    let wg = wg as usize;
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (points, flags) = (&inputs[0], &inputs[1]);
    let (boxes, out_flags) = outputs.split_at_mut(1);
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let mut acc = (0u32, EMPTY_BOX);
        for i in g * wg..(g * wg + wg).min(n) {
            let head = segbox::head(flags[i], i, mode);
            acc = box_combine(acc, (head, box_at(points, i, stride)));
        }
        store_box(&mut boxes[0], g, &acc.1);
        out_flags[0][g] = acc.0;
    }
}

/// `segbox_downsweep.comp`: buffers `[points, flags, carries, segment_ids,
/// origin, output]`.
pub fn segbox_downsweep(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let (inputs, output) = buffers.split_at_mut(5);
    box_downsweep(wg, groups, push, inputs, &mut output[0]);
}

/// `segbox_downsweep_far.comp`: buffers `[points, flags, carries,
/// segment_ids, origin, target, output]`, where `target` holds the device
/// address of `output` (not read here) and its length in boxes (word 2).
pub fn segbox_downsweep_far(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let capacity = buffers[5][2] as usize;
    let (inputs, rest) = buffers.split_at_mut(5);
    let output = &mut rest[1];
    let len = output.len().min(capacity * 6);
    box_downsweep(wg, groups, push, inputs, &mut output[..len]);
}

/// The box downsweep on `[points, flags, carries, segment_ids, origin]`
/// into `output` (segment boxes never past its end).
fn box_downsweep(wg: u32, groups: u32, push: &[u32], inputs: &[Vec<u32>], output: &mut [u32]) {
    let n = push[scan::N] as usize;
    let mode = push[scan::INCLUSIVE];
    let stride = push[scan::STRIDE] as usize;
    let wg = wg as usize;
    let (points, flags, carries, ids) = (&inputs[0], &inputs[1], &inputs[2], &inputs[3]);
    let origin = u32::from(inputs[4][0] != 0);
    for g in 0..groups as usize {
        if g * wg >= n.max(1) {
            continue;
        }
        let carry = box_at(carries, g, 0);
        let with_carry = |l: &(u32, Box6)| if l.0 != 0 { l.1 } else { box_union(&carry, &l.1) };
        let mut local = (0u32, EMPTY_BOX);
        for i in g * wg..(g * wg + wg).min(n) {
            let before = with_carry(&local);
            let head = segbox::head(flags[i], i, mode);
            local = box_combine(local, (head, box_at(points, i, stride)));
            if mode & 1 == segbox::SEGMENTS {
                let segment = ids[i].wrapping_sub(origin) as usize;
                if (i + 1 == n || flags[i + 1] != 0) && segment < output.len() / 6 {
                    store_segment_box(output, segment, &with_carry(&local));
                }
            } else {
                store_box(output, i, &before);
            }
        }
    }
}

/// Launch of [`segbox_reduce`]: `n` points of `stride` words (0: boxes),
/// the mode word `mode` (0 or [`segbox::CONTINUED`]).
pub fn segbox_reduce_launch(n: u32, wg: u32, stride: u32, mode: u32) -> Launch {
    let groups = n.div_ceil(wg);
    let width = if stride == 0 { BOX_WORDS } else { stride as usize };
    Launch {
        buffer_words: vec![
            n as usize * width,
            n as usize,
            groups as usize * BOX_WORDS,
            groups as usize,
        ],
        push: vec![n, mode, 0, stride],
        groups,
        prepare: sanitize_box_inputs,
    }
}

/// Launch of [`segbox_downsweep`] in `mode` on `n` points of `stride` words.
pub fn segbox_downsweep_launch(n: u32, wg: u32, mode: u32, stride: u32) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    let width = if stride == 0 { BOX_WORDS } else { stride as usize };
    Launch {
        buffer_words: vec![
            n as usize * width,
            n as usize,
            groups as usize * BOX_WORDS,
            n as usize,
            1,
            n.max(1) as usize * BOX_WORDS,
        ],
        push: vec![n, mode, 0, stride],
        groups,
        prepare: sanitize_box_inputs,
    }
}

/// Random words made valid box-kernel input: points and carries become
/// finite normal floats (GPUs may flush denormals and order NaNs freely),
/// flags 0/1, segment ids the inclusive scan of the flags.
fn sanitize_box_inputs(buffers: &mut [Vec<u32>], _tile: u32) {
    let to_float = |w: u32| {
        let v = (w % 2_000_001) as f32 / 1000.0 - 1000.0;
        v.to_bits()
    };
    for w in buffers[0].iter_mut() {
        *w = to_float(*w);
    }
    for f in buffers[1].iter_mut() {
        *f = u32::from(*f != 0);
    }
    for w in buffers[2].iter_mut() {
        *w = to_float(*w);
    }
    if buffers.len() == 6 {
        // Segment ids consistent with the flags and the origin: every
        // segment index lands in the output.
        buffers[3] = scan_sequential(&buffers[1], true);
        buffers[4][0] = buffers[1].first().copied().unwrap_or(0);
    }
}

/// `segbox_carry.comp`: buffers `[segment_ids, origin, boxes, carry]`: the
/// box of the segment open at the end of a chunk of `n` elements, the carry
/// into the next chunk.
pub fn segbox_carry(_wg: u32, _groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    if n == 0 {
        return;
    }
    let origin = u32::from(buffers[1][0] != 0);
    let segment = buffers[0][n - 1].wrapping_sub(origin) as usize;
    let b = segment_box_at(&buffers[2], segment);
    store_box(&mut buffers[3], 0, &b);
}

/// `segbox_carry_far.comp`: buffers `[segment_ids, origin, target, carry,
/// boxes]`, `target` holding the address of `boxes` and its length in boxes.
pub fn segbox_carry_far(_wg: u32, _groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    if n == 0 {
        return;
    }
    let origin = u32::from(buffers[1][0] != 0);
    let capacity = buffers[2][2].max(1) as usize;
    let segment = (buffers[0][n - 1].wrapping_sub(origin) as usize).min(capacity - 1);
    let b = segment_box_at(&buffers[4], segment);
    store_box(&mut buffers[3], 0, &b);
}

/// Launch of [`segbox_carry`] on a chunk of `n` elements.
pub fn segbox_carry_launch(n: u32) -> Launch {
    Launch {
        buffer_words: vec![n.max(1) as usize, 1, n.max(1) as usize * 6, BOX_WORDS],
        push: vec![n, 0, 0, 0],
        groups: 1,
        prepare: sanitize_carry_inputs,
    }
}

/// Random words made valid [`segbox_carry`] input: the last segment id
/// names a box of the buffer.
fn sanitize_carry_inputs(buffers: &mut [Vec<u32>], _tile: u32) {
    let boxes = (buffers[2].len() / 6).max(1) as u32;
    let origin = buffers[1][0] & 1;
    buffers[1][0] = origin;
    if let Some(last) = buffers[0].last_mut() {
        *last = origin + *last % boxes;
    }
}

/// The device-wide segmented box reduction on the CPU by the GPU's schedule:
/// the box of every segment of `n` points (`stride` words each, xyz first),
/// `chunk` points at a time as the Vulkan driver runs it past one binding
/// (`u32::MAX`: one chunk): each chunk's levels, its top level opening with
/// the carry that [`segbox_carry`] took from the chunk before.
pub fn segbox_device(points: &[u32], flags: &[u32], n: u32, stride: u32, wg: u32, chunk: u32) -> Vec<Box6> {
    let width = if stride == 0 { BOX_WORDS } else { stride as usize };
    let flags = &flags[..n as usize];
    let ids = scan_sequential(flags, true);
    let origin = vec![flags.first().copied().unwrap_or(0)];
    let segments = compact_sequential(flags).len() + usize::from(n > 0 && flags.first() == Some(&0));
    let mut out = vec![0u32; segments.max(1) * 6];
    let mut carry = vec![0u32; BOX_WORDS];
    store_box(&mut carry, 0, &EMPTY_BOX);
    let mut start = 0u32;
    loop {
        let len = chunk.max(1).min(n - start);
        let range = start as usize..(start + len) as usize;
        let continued = if start > 0 { segbox::CONTINUED } else { 0 };
        let levels = scan_levels(len, wg);
        let chunk_points = points[range.start * width..range.end * width].to_vec();
        let mut inputs: Vec<(Vec<u32>, Vec<u32>)> = vec![(chunk_points, flags[range.clone()].to_vec())];
        for j in 1..levels.len() {
            let count = levels[j] as usize;
            let (p, f) = std::mem::take(&mut inputs[j - 1]);
            let s = if j == 1 { stride } else { 0 };
            let mut bufs = vec![p, f, vec![0u32; count * BOX_WORDS], vec![0u32; count]];
            segbox_reduce(wg, levels[j], &[levels[j - 1], continued, 0, s], &mut bufs);
            let of = bufs.pop().unwrap_or_default();
            let ob = bufs.pop().unwrap_or_default();
            let f = bufs.pop().unwrap_or_default();
            let p = bufs.pop().unwrap_or_default();
            inputs[j - 1] = (p, f);
            inputs.push((ob, of));
        }
        let mut carries = carry.clone();
        for j in (0..levels.len()).rev() {
            let groups = levels[j].div_ceil(wg).max(1);
            let (p, f) = std::mem::take(&mut inputs[j]);
            let (mode, s, target) = if j == 0 {
                (segbox::SEGMENTS, stride, std::mem::take(&mut out))
            } else {
                (segbox::CARRY, 0, vec![0u32; levels[j] as usize * BOX_WORDS])
            };
            let id_buf = if j == 0 {
                ids[range.clone()].to_vec()
            } else {
                vec![0u32; levels[j] as usize]
            };
            let mut bufs = vec![p, f, std::mem::take(&mut carries), id_buf, origin.clone(), target];
            segbox_downsweep(wg, groups, &[levels[j], mode | continued, 0, s], &mut bufs);
            let result = bufs.pop().unwrap_or_default();
            if j == 0 {
                out = result;
            } else {
                carries = result;
            }
        }
        start += len;
        if start >= n {
            break;
        }
        let mut bufs = vec![
            ids[range].to_vec(),
            origin.clone(),
            std::mem::take(&mut out),
            carry,
        ];
        segbox_carry(1, 1, &[len, 0, 0, 0], &mut bufs);
        carry = bufs.pop().unwrap_or_default();
        out = bufs.pop().unwrap_or_default();
    }
    (0..segments).map(|k| segment_box_at(&out, k)).collect()
}

/// The sequential oracle: the box of every segment (element 0 always starts one).
pub fn segbox_sequential(points: &[u32], flags: &[u32], n: usize, stride: usize) -> Vec<Box6> {
    let mut out: Vec<Box6> = Vec::new();
    for i in 0..n {
        let p = box_at(points, i, stride);
        if i == 0 || flags[i] != 0 {
            out.push(p);
        } else if let Some(last) = out.last_mut() {
            *last = box_union(last, &p);
        }
    }
    out
}

#[cfg(test)]
mod box_tests {
    use super::*;

    /// The twin schedule, in one chunk and in chunks that cut segments
    /// anywhere (mid-tile, at tile starts, one point), against the
    /// sequential loop, for open and explicit first heads.
    #[test]
    fn chunked_box_schedule_matches_the_sequential_loop() {
        let n = 5000u32;
        let points: Vec<u32> = (0..n * 4)
            .map(|i| ((i.wrapping_mul(2_654_435_761) >> 9) % 20_001) as f32 * 0.01 - 100.0)
            .map(f32::to_bits)
            .collect();
        let layouts: Vec<Vec<u32>> = vec![
            (0..n).map(|i| u32::from(i == 0)).collect(),
            vec![0; n as usize],
            vec![1; n as usize],
            (0..n).map(|i| u32::from(i > 0 && i % 777 == 0)).collect(),
            (0..n)
                .map(|i| u32::from(i.wrapping_mul(40_503) % 7 == 0))
                .collect(),
        ];
        for flags in &layouts {
            let oracle = segbox_sequential(&points, flags, n as usize, 4);
            for chunk in [u32::MAX, 4096, 1000, 64, 1] {
                for wg in [16u32, 64] {
                    let got = segbox_device(&points, flags, n, 4, wg, chunk);
                    assert!(got == oracle, "chunk {chunk} wg {wg}: boxes differ");
                }
            }
        }
    }
}

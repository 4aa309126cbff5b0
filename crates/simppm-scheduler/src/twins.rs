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
    /// be the scan of flags); tests that fill buffers at random call it.
    pub prepare: fn(&mut [Vec<u32>]),
}

/// A [`Launch::prepare`] for kernels that accept any contents.
pub fn any_input(_: &mut [Vec<u32>]) {}

/// The launch of one level of the scan kernels for `n` elements with tiles
/// of `wg`; `inclusive` selects the downsweep's flavour.
pub fn scan_reduce_launch(n: u32, wg: u32) -> Launch {
    let groups = n.div_ceil(wg);
    Launch {
        buffer_words: vec![n as usize, groups as usize],
        push: vec![n, 0, 0],
        groups,
        prepare: any_input,
    }
}

/// See [`scan_reduce_launch`].
pub fn scan_downsweep_launch(n: u32, wg: u32, inclusive: bool) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    Launch {
        buffer_words: vec![n as usize, groups as usize, n as usize],
        push: vec![n, u32::from(inclusive), 0],
        groups,
        prepare: any_input,
    }
}

/// Push constants of the scan kernels: `[n, inclusive, groups_x]`.
pub mod scan {
    /// Elements in this level.
    pub const N: usize = 0;
    /// 1: inclusive, 0: exclusive.
    pub const INCLUSIVE: usize = 1;
    /// Workgroups per row of the 2-D grid (not used by the twins).
    pub const GROUPS_X: usize = 2;
    /// Push-constant words.
    pub const WORDS: u32 = 3;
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

/// The levels of a device-wide reduce-then-scan of `n` elements with tiles
/// of `wg`: `[n, ⌈n/wg⌉, ⌈n/wg²⌉, …]` down to the first level that fits one
/// tile. Shared by the Vulkan driver and [`scan_device`], so both run the
/// same schedule.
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
        scan_reduce(wg, levels[j], &[levels[j - 1], 0, 0], &mut bufs);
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
        scan_downsweep(wg, groups, &[levels[j], u32::from(incl), 0], &mut bufs);
        scanned[j] = std::mem::take(&mut bufs[2]);
        offsets = scanned[j].clone();
    }
    let out = std::mem::take(&mut scanned[0]);
    (out, scanned)
}

/// The sequential oracle: a plain loop.
pub fn scan_sequential(values: &[u32], inclusive: bool) -> Vec<u32> {
    let mut running = 0u32;
    values
        .iter()
        .map(|&v| {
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

/// `segscan_reduce.comp`: buffers `[values, flags, out_values, out_flags]`;
/// the monoid product of each tile.
pub fn segscan_reduce(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let wg = wg as usize;
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (values, flags) = (&inputs[0], &inputs[1]);
    let (out_values, out_flags) = outputs.split_at_mut(1);
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let mut acc = (0u32, 0u32);
        for i in g * wg..(g * wg + wg).min(n) {
            acc = segmented_combine(acc, (u32::from(flags[i] != 0), values[i]));
        }
        out_values[0][g] = acc.1;
        out_flags[0][g] = acc.0;
    }
}

/// `segscan_downsweep.comp`: buffers `[values, flags, offsets, output]`.
pub fn segscan_downsweep(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let mode = push[scan::INCLUSIVE];
    let wg = wg as usize;
    let (inputs, output) = buffers.split_at_mut(3);
    let (values, flags, offsets) = (&inputs[0], &inputs[1], &inputs[2]);
    let output = &mut output[0];
    for g in 0..groups as usize {
        if g * wg >= n.max(1) {
            continue;
        }
        let carry = offsets[g];
        let mut local = (0u32, 0u32);
        let value_of = |l: (u32, u32)| if l.0 != 0 { l.1 } else { carry.wrapping_add(l.1) };
        for i in g * wg..(g * wg + wg).min(n) {
            let before = value_of(local);
            local = segmented_combine(local, (u32::from(flags[i] != 0), values[i]));
            let inclusive = value_of(local);
            output[i] = match mode {
                segscan::INCLUSIVE => inclusive,
                segscan::EXCLUSIVE => inclusive.wrapping_sub(values[i]),
                _ => before,
            };
        }
    }
}

/// Launch of one level of [`segscan_reduce`].
pub fn segscan_reduce_launch(n: u32, wg: u32) -> Launch {
    let groups = n.div_ceil(wg);
    Launch {
        buffer_words: vec![n as usize, n as usize, groups as usize, groups as usize],
        push: vec![n, 0, 0],
        groups,
        prepare: any_input,
    }
}

/// Launch of one level of [`segscan_downsweep`] in `mode`.
pub fn segscan_downsweep_launch(n: u32, wg: u32, mode: u32) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    Launch {
        buffer_words: vec![n as usize, n as usize, groups as usize, n as usize],
        push: vec![n, mode, 0],
        groups,
        prepare: any_input,
    }
}

/// The whole device-wide segmented scan on the CPU by the GPU's schedule
/// (the levels of [`scan_levels`]); returns the output and every level's
/// carries.
pub fn segscan_device(values: &[u32], flags: &[u32], wg: u32, mode: u32) -> (Vec<u32>, Vec<Vec<u32>>) {
    let n = values.len() as u32;
    let levels = scan_levels(n, wg);
    let mut vals: Vec<Vec<u32>> = vec![values.to_vec()];
    let mut flgs: Vec<Vec<u32>> = vec![flags.to_vec()];
    for j in 1..levels.len() {
        let len = levels[j] as usize;
        let mut bufs = vec![
            std::mem::take(&mut vals[j - 1]),
            std::mem::take(&mut flgs[j - 1]),
            vec![0u32; len],
            vec![0u32; len],
        ];
        segscan_reduce(wg, levels[j], &[levels[j - 1], 0, 0], &mut bufs);
        flgs.push(bufs.pop().unwrap_or_default());
        vals.push(bufs.pop().unwrap_or_default());
        flgs[j - 1] = bufs.pop().unwrap_or_default();
        vals[j - 1] = bufs.pop().unwrap_or_default();
    }
    let mut offsets = vec![0u32];
    let mut carries = vec![Vec::new(); levels.len()];
    for j in (0..levels.len()).rev() {
        let groups = levels[j].div_ceil(wg).max(1);
        let m = if j == 0 { mode } else { segscan::CARRY };
        let mut bufs = vec![
            std::mem::take(&mut vals[j]),
            std::mem::take(&mut flgs[j]),
            std::mem::take(&mut offsets),
            vec![0u32; levels[j] as usize],
        ];
        segscan_downsweep(wg, groups, &[levels[j], m, 0], &mut bufs);
        carries[j] = bufs.pop().unwrap_or_default();
        offsets = carries[j].clone();
    }
    let out = std::mem::take(&mut carries[0]);
    (out, carries)
}

/// The sequential oracle of the segmented scan.
pub fn segscan_sequential(values: &[u32], flags: &[u32], inclusive: bool) -> Vec<u32> {
    let mut running = 0u32;
    values
        .iter()
        .zip(flags)
        .map(|(&v, &f)| {
            if f != 0 {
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
            if keep {
                indices[0][offsets[i] as usize] = i as u32;
            }
            if i == n - 1 {
                count[0][0] = offsets[i].wrapping_add(u32::from(keep));
            }
        }
    }
}

/// Launch of [`compact_scatter`] on `n` flags; `prepare` makes the offsets
/// the exclusive scan of the flags, as the compaction driver does.
pub fn compact_scatter_launch(n: u32, wg: u32) -> Launch {
    Launch {
        buffer_words: vec![n as usize, n as usize, n.max(1) as usize, 1],
        push: vec![n, 0, 0],
        groups: n.div_ceil(wg).max(1),
        prepare: |buffers| {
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

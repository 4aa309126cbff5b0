//! The node queue: a stack of frontiers per (query group, photon group),
//! each level run when it fits the memory budget, split into batches of
//! nodes (depth first over batches) when it does not, and a single node
//! that alone cannot fit made into leaves.

use crate::backend::Backend;
use crate::kernels::{LevelKernel, ELEMENT_WORKGROUP};
use crate::levels::*;
use crate::observe::{observe_next, observe_partition, Snapshot};
use crate::BfsOutput;
use simppm_search::lobe::{self};
use simppm_search::twins::bfs::{
    self as level, column, mode, node, push, PHOTON_ELEMENT_WORDS, QUERY_ELEMENT_WORDS,
};
use simppm_search::{Photon, Query};

/// Whether a frontier must be cut into two batches before its level runs:
/// the level would overrun the budget, or a buffer would exceed a binding.
pub(crate) fn must_split<B: Backend>(fr: &Frontier<B>, held: u64, sched: &Schedule<'_>) -> bool {
    let element_words = PHOTON_ELEMENT_WORDS as u64;
    // The widest per-node buffers of the level: two children of
    // node::WORDS, two boxes of 6 and two count entries per column.
    let node_words = 2 * (node::WORDS.max(6).max(column::COUNT).max(level::leaf::WORDS)) as u64;
    let too_wide = u64::from(fr.p) * 2 * element_words > sched.max_words
        || u64::from(fr.n) * node_words + 1 > sched.max_words;
    fr.n > 1 && (held + fr.bytes() + phase_a_bytes(fr.n, fr.q, fr.p) > sched.budget || too_wide)
}

/// The search of one query group against one photon group, adding to the
/// group's accumulators and to `out`'s counters: a stack of frontiers, each
/// level in named steps (split the frontier if it cannot fit, partition,
/// next level, leaf radiance), observed between steps when asked.
pub(crate) fn search_group<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    photons: &[Photon],
    acc: &Accumulators<B>,
    sched: &mut Schedule<'_>,
    out: &mut BfsOutput,
    observer: &mut Option<&mut dyn FnMut(Snapshot<'_>)>,
) -> Result<(), B::Error> {
    let (nq, np) = (queries.len() as u32, photons.len() as u32);
    // Inputs, uploaded once: every binding holds at most 16 bytes per element.
    let flat = |f: &dyn Fn(usize) -> [u32; 4], n: usize| -> Vec<u32> { (0..n).flat_map(f).collect() };
    let inputs = PhotonInputs::<B> {
        p_dir: backend.upload(
            "photon directions",
            &flat(
                &|i| to_words(photons[i].direction, photons[i].normal),
                photons.len(),
            ),
        )?,
        p_flux: backend.upload(
            "photon flux",
            &flat(&|i| to_words(photons[i].flux, photons[i].depth), photons.len()),
        )?,
    };
    let lobe_bytes = if acc.weighted {
        4 * lobe::WORDS as u64 * u64::from(nq)
    } else {
        0
    };
    let fixed_bytes = 16 * 2 * u64::from(np) + 16 * 2 * u64::from(nq) + 8 * u64::from(nq) + lobe_bytes;

    let mut root = vec![0u32; node::WORDS];
    root[node::Q_CNT] = nq;
    root[node::P_CNT] = np;
    let first = Frontier::<B> {
        nodes: backend.upload("nodes", &root)?,
        qe: backend.upload(
            "query elements",
            &flat(&|i| to_words(queries[i].position, i as u32), queries.len()),
        )?,
        qn: backend.upload("query nodes", &vec![0u32; queries.len()])?,
        pe: backend.upload(
            "photon elements",
            &flat(&|i| to_words(photons[i].position, i as u32), photons.len()),
        )?,
        pn: backend.upload("photon nodes", &vec![0u32; photons.len()])?,
        n: 1,
        q: nq,
        p: np,
        depth: 0,
        mode: mode::ROOT,
    };
    let pb = PushBase {
        r: sched.r,
        leaf_queries: sched.search.leaf_queries as u32,
        stall_levels: sched.search.stall_levels,
    };
    let mut stack = vec![first];
    let mut held: u64 = fixed_bytes + stack.iter().map(Frontier::bytes).sum::<u64>();
    out.peak_bytes = out.peak_bytes.max(held);
    while let Some(mut fr) = stack.pop() {
        held -= fr.bytes();
        // Too big for the budget or a binding before it starts, or once its
        // next level's counts are known: two batches instead (only the
        // first is a new peak: the second's bytes were counted in phase A).
        let before = must_split(&fr, held, sched);
        let part = if before {
            None
        } else {
            partition(backend, &mut fr, held, sched, pb, out)?
        };
        let Some(part) = part else {
            let (a, b) = split_frontier(backend, fr)?;
            out.batches += 1;
            held += a.bytes() + b.bytes();
            if before {
                out.peak_bytes = out.peak_bytes.max(held);
            }
            stack.push(b);
            stack.push(a);
            continue;
        };
        sched.step += 1;
        if let Some(obs) = observer.as_deref_mut() {
            observe_partition(backend, &fr, &part, sched, obs)?;
        }
        let Partition {
            scratch,
            ranks,
            records,
        } = part;
        drop(scratch);
        out.levels += 1;
        let next = next_level(backend, &fr, &records, ranks, pb)?;
        leaf_radiance(backend, &next, &records, acc, &inputs, pb, fr.mode)?;
        if let Some(obs) = observer.as_deref_mut() {
            observe_next(backend, &fr, &next, acc, queries.len(), sched, obs)?;
        }
        drop(records);
        out.stats.nodes += u64::from(next.n) + u64::from(next.leaves_n);
        out.stats.leaves += u64::from(next.leaves_n);
        out.stats.leaf_photons += u64::from(next.leaf_p);
        if next.n + next.leaves_n > 0 {
            out.stats.max_depth = out.stats.max_depth.max(fr.depth);
        }
        if next.n > 0 {
            let next = Frontier {
                nodes: next.nodes,
                qe: next.qe,
                qn: next.qn,
                pe: next.pe,
                pn: next.pn,
                n: next.n,
                q: next.q,
                p: next.p,
                depth: fr.depth + 1,
                mode: 0,
            };
            held += next.bytes();
            stack.push(next);
        }
    }
    Ok(())
}

/// Splits a frontier of two or more nodes into two batches (first half of
/// the nodes, second half), each with its own compact buffers.
pub(crate) fn split_frontier<B: Backend>(
    backend: &mut B,
    fr: Frontier<B>,
) -> Result<(Frontier<B>, Frontier<B>), B::Error> {
    let half = fr.n / 2;
    let mid = backend.read(&fr.nodes, half as usize * node::WORDS, node::WORDS)?;
    let (q0, p0) = (mid[node::Q_OFF], mid[node::P_OFF]);
    let part = |backend: &mut B, from: u32, to: u32, qa: u32, qb: u32, pa: u32, pb: u32| {
        let nodes = backend.copy(
            "nodes",
            &fr.nodes,
            from as usize * node::WORDS,
            (to - from) as usize * node::WORDS,
        )?;
        let qe = backend.copy(
            "query elements",
            &fr.qe,
            qa as usize * QUERY_ELEMENT_WORDS,
            (qb - qa) as usize * QUERY_ELEMENT_WORDS,
        )?;
        let qn = backend.copy("query nodes", &fr.qn, qa as usize, (qb - qa) as usize)?;
        let pe = backend.copy(
            "photon elements",
            &fr.pe,
            pa as usize * PHOTON_ELEMENT_WORDS,
            (pb - pa) as usize * PHOTON_ELEMENT_WORDS,
        )?;
        let pn = backend.copy("photon nodes", &fr.pn, pa as usize, (pb - pa) as usize)?;
        if from > 0 {
            let mut w = [0u32; 8];
            w[push::N] = to - from;
            w[3] = qa;
            w[4] = pa;
            backend.run(
                LevelKernel::Rebase,
                groups_for(to - from, ELEMENT_WORKGROUP),
                &w,
                &[&nodes],
            )?;
            for (ids, len) in [(&qn, qb - qa), (&pn, pb - pa)] {
                let mut w = [0u32; 8];
                w[push::N] = len;
                w[push::MODE] = 1;
                w[3] = from;
                backend.run(
                    LevelKernel::Rebase,
                    groups_for(len, ELEMENT_WORKGROUP),
                    &w,
                    &[ids],
                )?;
            }
        }
        Ok::<_, B::Error>(Frontier {
            nodes,
            qe,
            qn,
            pe,
            pn,
            n: to - from,
            q: qb - qa,
            p: pb - pa,
            depth: fr.depth,
            mode: fr.mode,
        })
    };
    let a = part(backend, 0, half, 0, q0, 0, p0)?;
    let b = part(backend, half, fr.n, q0, fr.q, p0, fr.p)?;
    Ok((a, b))
}

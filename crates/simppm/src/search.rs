//! The range search a render runs: the recursive CPU search, or the
//! breadth-first search on a Vulkan device.

use crate::error::{Error, Result};
use crate::integrators::ppm::GlossyQuery;
use simppm_scheduler::{self as bfs, BfsPairs, BfsParams};
use simppm_search::lobe::Lobe;
use simppm_search::{Photon, Query, SearchParams, SearchStats};
use simppm_vulkan::{Context, ContextOptions, VulkanSearch};

/// Which search backend a render asks for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BackendChoice {
    /// Vulkan on a real GPU, the CPU otherwise (a CPU Vulkan driver such as
    /// lavapipe is far slower than the CPU search).
    Auto,
    /// The recursive CPU search.
    #[default]
    Cpu,
    /// The Vulkan search on whatever device Vulkan offers (`SIMPPM_VK_DEVICE`
    /// picks one), lavapipe included.
    Vulkan,
}

/// Which search computed a pass.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SearchForm {
    /// The recursive CPU search (chosen, or after a Vulkan failure).
    #[default]
    Cpu,
    /// The breadth-first search on the Vulkan device.
    Vulkan,
}

/// The search engine of a render.
#[derive(Debug)]
pub struct SearchEngine {
    vulkan: Option<Box<VulkanSearch>>,
    budget: Option<u64>,
    notices: Vec<String>,
}

impl SearchEngine {
    /// Opens the backend `choice` asks for. Without a usable Vulkan device,
    /// `Vulkan` and `Auto` fall back to the CPU with a notice, unless
    /// `SIMPPM_REQUIRE_VULKAN=1` makes that an error. `budget` bounds the
    /// Vulkan search's device memory (bytes; default half the device heap).
    pub fn open(choice: BackendChoice, budget: Option<u64>) -> Result<Self> {
        let mut engine = Self {
            vulkan: None,
            budget,
            notices: Vec::new(),
        };
        if choice == BackendChoice::Cpu {
            return Ok(engine);
        }
        let opened = Context::new(&ContextOptions { validation: false });
        match opened {
            Ok(ctx) if choice == BackendChoice::Auto && !ctx.info().is_gpu => {
                engine.notices.push(format!(
                    "backend auto: the only Vulkan device, {} ({}), runs on the CPU and is slower than the \
                     CPU search; using the CPU (--backend vulkan forces it)",
                    ctx.info().name,
                    ctx.info().device_type
                ));
            }
            Ok(ctx) => match VulkanSearch::new(ctx) {
                Ok(v) => engine.vulkan = Some(Box::new(v)),
                Err(e) => engine.fall_back(e)?,
            },
            Err(e) => engine.fall_back(e)?,
        }
        Ok(engine)
    }

    fn fall_back(&mut self, e: simppm_vulkan::Error) -> Result<()> {
        if simppm_vulkan::vulkan_required() {
            return Err(Error::Vulkan(format!(
                "{e} (SIMPPM_REQUIRE_VULKAN=1 forbids falling back to the CPU)"
            )));
        }
        self.vulkan = None;
        self.notices
            .push(format!("Vulkan unavailable ({e}); using the CPU search"));
        Ok(())
    }

    /// One line naming the backend and its device.
    pub fn description(&self) -> String {
        match &self.vulkan {
            Some(v) => {
                let i = v.context().info();
                format!(
                    "vulkan (breadth-first) on {} ({}, {}, subgroup {})",
                    i.name, i.device_type, i.driver, i.subgroup_size
                )
            }
            None => format!("cpu (recursive, {} threads)", rayon::current_num_threads()),
        }
    }

    /// Whether the Vulkan search is in use.
    pub fn is_vulkan(&self) -> bool {
        self.vulkan.is_some()
    }

    /// Notices (fallbacks) since the last call.
    pub fn take_notices(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notices)
    }

    fn bfs_params(&self, radius: f32) -> BfsParams {
        BfsParams {
            search: SearchParams::new(radius),
            memory_budget: self.budget,
        }
    }

    /// Per-query radiance of one pass (each query searching within its own
    /// radius, `radius` the largest of them), and which search computed it. A
    /// Vulkan failure mid-render (device lost or hung, out of memory) falls
    /// back to the CPU for this and later passes with a notice, or is an
    /// error under `SIMPPM_REQUIRE_VULKAN=1`.
    pub fn radiance(
        &mut self,
        queries: &[Query],
        photons: &[Photon],
        radius: f32,
    ) -> Result<(Vec<[f32; 3]>, SearchStats, SearchForm)> {
        let params = self.bfs_params(radius);
        if let Some(v) = self.vulkan.as_deref_mut() {
            match bfs::search(v, queries, photons, &params) {
                Ok(out) => return Ok((out.radiance, out.stats, SearchForm::Vulkan)),
                Err(e) => self.fall_back(e)?,
            }
        }
        let (radiance, stats) = simppm_search::radiance(queries, photons, &SearchParams::new(radius));
        Ok((radiance, stats, SearchForm::Cpu))
    }

    /// The photons in range of each query (each within its own radius,
    /// `radius` the largest), listed by the breadth-first search on Vulkan
    /// for vertex merging to weigh on the host; `None` on the CPU, whose
    /// search weighs them in its leaves (`simppm_search::weighted_sums`,
    /// the same pairs in the same order). Failures fall back as in
    /// [`SearchEngine::radiance`].
    pub fn pairs(
        &mut self,
        queries: &[Query],
        photons: &[Photon],
        radius: f32,
    ) -> Result<(Option<BfsPairs>, SearchForm)> {
        let params = self.bfs_params(radius);
        if let Some(v) = self.vulkan.as_deref_mut() {
            match bfs::search_pairs(v, queries, photons, &params) {
                Ok(out) => return Ok((Some(out), SearchForm::Vulkan)),
                Err(e) => self.fall_back(e)?,
            }
        }
        Ok((None, SearchForm::Cpu))
    }

    /// Per-query radiance at the glossy query locations of one pass, each
    /// photon weighed by the query's BSDF ([`crate::integrators::ppm::glossy_radiance`]
    /// on the CPU; the radiance kernel's weighted mode on Vulkan, which sums
    /// the same terms in the same order), and which search computed it.
    /// Failures fall back as in [`SearchEngine::radiance`].
    pub fn glossy_radiance(
        &mut self,
        queries: &[GlossyQuery],
        photons: &[Photon],
        radius: f32,
    ) -> Result<(Vec<[f32; 3]>, SearchStats, SearchForm)> {
        let params = self.bfs_params(radius);
        if let Some(v) = self.vulkan.as_deref_mut() {
            let records: Vec<Query> = queries.iter().map(|g| g.query).collect();
            let lobes: Vec<Lobe> = queries.iter().map(|g| g.lobe).collect();
            match bfs::search_weighted(v, &records, &lobes, photons, &params) {
                Ok(out) => return Ok((out.radiance, out.stats, SearchForm::Vulkan)),
                Err(e) => self.fall_back(e)?,
            }
        }
        let (radiance, stats) = crate::integrators::ppm::glossy_radiance(queries, photons, radius);
        Ok((radiance, stats, SearchForm::Cpu))
    }
}

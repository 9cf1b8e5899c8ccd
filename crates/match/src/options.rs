//! Options of the pipeline: basis sizes, the ZoomOut schedule, and the options of each method.

use noniso_refine::dnd::DndOptions;
use noniso_refine::elastic::ElasticOptions;
use noniso_refine::rhm::RhmOptions;
use noniso_spectral::EigenOptions;
use noniso_spectral::fmap::{AutoFmapOptions, IcpOptions, VertexRecovery};

/// Options of [`crate::run`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct MatchOptions {
    /// Size k0 of the square functional map a chain starts from (the automatic and landmark
    /// estimates, or the functional map of a given pointwise map). Default 20.
    pub k0: usize,
    /// Final ZoomOut size k (`--k`). Default 80 (a 20 → 80 ZoomOut, the setting of the issue's
    /// pyFM comparison).
    pub k: usize,
    /// ZoomOut increment. Default 1 (Melzi et al. 2019).
    pub zoomout_step: usize,
    /// ZoomOut's vertex recovery. Default the published one (eq. 2.6 form, as pyFM).
    pub zoomout_recovery: VertexRecovery,
    /// ICP (stage `icp`). Default: 10 iterations, orthogonal, eq. 2.6 recovery.
    pub icp: IcpOptions,
    /// DND (stage `dnd`). Default: precise recovery, k1 = 60, k2 = 50 (Fig. 2.3), no ICP.
    pub dnd: DndOptions,
    /// RHM (stage `rhm`). Default: the paper's (α = 5e-4, the β ramp, N = 200, 300 embedding
    /// samples).
    pub rhm: RhmOptions,
    /// Elastic correspondence (stage `elastic`). Default: the paper's (E_bij, α = 20,
    /// η = 0.002, β 1e3 → 2e5 over 200 of K = 300, γ = 2e4).
    pub elastic: ElasticOptions,
    /// The descriptor-only initialization (no landmarks, no map).
    pub auto: AutoFmapOptions,
    /// Eigensolver options.
    pub eigen: EigenOptions,
    /// Eigenpairs per shape; `None` = the largest size any stage uses.
    pub basis_k: Option<usize>,
    /// Also run the chain M2 → M1 (for `--reverse-output`).
    pub reverse: bool,
}

impl Default for MatchOptions {
    fn default() -> Self {
        Self {
            k0: 20,
            k: 80,
            zoomout_step: 1,
            zoomout_recovery: VertexRecovery::Obcs,
            icp: IcpOptions::default(),
            dnd: DndOptions::default(),
            rhm: RhmOptions::default(),
            elastic: ElasticOptions::default(),
            auto: AutoFmapOptions::default(),
            eigen: EigenOptions::default(),
            basis_k: None,
            reverse: false,
        }
    }
}

impl MatchOptions {
    /// Eigenpairs each shape needs for the chain: the explicit [`MatchOptions::basis_k`], or
    /// the largest of k0, k, DND's k1 and k2, and (for the automatic initialization) the
    /// descriptors' size.
    pub fn basis_size(&self, automatic: bool) -> usize {
        self.basis_k.unwrap_or_else(|| {
            let k = self.k0.max(self.k).max(self.dnd.k1).max(self.dnd.k2);
            if automatic {
                k.max(self.auto.descriptor_k)
            } else {
                k
            }
        })
    }
}

//! Siamese metric learning of the target metric D0 (thesis §5.3): two copies of the metric
//! alignment layer with shared D0, the L2 hinge loss (5.3) with margin m, and gradient descent
//! on D0 using the implicit gradient of App. C.

use faer::{Mat, MatRef};
use rand::SeedableRng;
use rand::rngs::SmallRng;
use rand::seq::SliceRandom;

use crate::error::{GwError, Result};
use crate::layer::{LayerInput, MetricAlignmentLayer, WarmState};

/// Hinge loss (5.3): ‖f0 − g0‖₂ for shapes of the same class, max(0, m − ‖f0 − g0‖₂)
/// otherwise. Returns (L, dL/df0, dL/dg0) (a zero subgradient where the norm vanishes).
pub fn hinge_loss(
    f0: MatRef<'_, f64>,
    g0: MatRef<'_, f64>,
    same: bool,
    margin: f64,
) -> (f64, Mat<f64>, Mat<f64>) {
    let (r, c) = (f0.nrows(), f0.ncols());
    let diff = Mat::from_fn(r, c, |i, j| f0[(i, j)] - g0[(i, j)]);
    let mut nrm = 0.0;
    for j in 0..c {
        for i in 0..r {
            nrm += diff[(i, j)] * diff[(i, j)];
        }
    }
    let nrm = nrm.sqrt();
    let (loss, coef) = if same {
        (nrm, if nrm > 0.0 { 1.0 / nrm } else { 0.0 })
    } else if nrm < margin {
        (margin - nrm, if nrm > 0.0 { -1.0 / nrm } else { 0.0 })
    } else {
        (0.0, 0.0)
    };
    let df = Mat::from_fn(r, c, |i, j| coef * diff[(i, j)]);
    let dg = Mat::from_fn(r, c, |i, j| -coef * diff[(i, j)]);
    (loss, df, dg)
}

/// Options of the Siamese metric learning (§5.3, §5.4).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct SiameseOptions {
    /// Margin m of (5.3); 50 for SHREC'11 ("approximately the average distance between pairs
    /// from different classes", §5.4) — scale it to the images' norms. Default 50.
    pub margin: f64,
    /// Step size of the gradient descent on D0. Default 1e-3.
    pub learning_rate: f64,
    /// Scale each step by 1/max|∇| so that `learning_rate` is the largest change of an entry of
    /// D0 (max-normalized, so in units of the grid diameter). Default true.
    pub normalize_step: bool,
    /// Epochs (§5.4: 100 for SHREC'11). Default 100.
    pub epochs: usize,
    /// Seed of the per-epoch random permutations. Default 0.
    pub seed: u64,
    /// false (default, §5.3): each epoch pairs subsequent shapes of a random permutation and
    /// takes one step per pair. true: full-batch gradient descent, one step per epoch on the
    /// mean loss over all pairs (deterministic; monotone for small steps).
    pub all_pairs: bool,
    /// Keep the D0 of the epoch with the smallest training loss ("we use the Siamese network
    /// with the smallest training error", §5.3) instead of the last one. In pair mode that is
    /// D0 at the end of the epoch with the smallest mean loss (measured during the epoch); in
    /// `all_pairs` mode the D0 the smallest loss was evaluated at. Default true.
    pub keep_best: bool,
}

impl Default for SiameseOptions {
    fn default() -> Self {
        Self {
            margin: 50.0,
            learning_rate: 1e-3,
            normalize_step: true,
            epochs: 100,
            seed: 0,
            all_pairs: false,
            keep_best: true,
        }
    }
}

/// Training record.
#[derive(Debug, Clone, Default)]
pub struct SiameseHistory {
    /// Mean training loss of each epoch (over its pairs, before each update).
    pub epoch_losses: Vec<f64>,
    /// Number of D0 updates.
    pub steps: usize,
    /// Epoch (0-based) whose D0 was kept (the last one unless `keep_best`).
    pub kept_epoch: usize,
}

/// One descent step on D0 with the symmetrized gradient (projected on symmetric matrices with
/// zero diagonal and non-negative entries).
fn step(layer: &mut MetricAlignmentLayer, g: &Mat<f64>, o: &SiameseOptions) -> Result<()> {
    let n0 = g.nrows();
    let mut m = 0.0f64;
    for j in 0..n0 {
        for i in 0..n0 {
            if i != j {
                m = m.max(g[(i, j)].abs());
            }
        }
    }
    if m == 0.0 {
        return Ok(());
    }
    let s = if o.normalize_step {
        o.learning_rate / m
    } else {
        o.learning_rate
    };
    let d0 = layer.d0();
    let new = Mat::from_fn(n0, n0, |i, j| {
        if i == j {
            0.0
        } else {
            (d0[(i, j)] - s * 0.5 * (g[(i, j)] + g[(j, i)])).max(0.0)
        }
    });
    layer.set_d0(new)
}

/// Trains D0 (§5.3): each epoch draws a random permutation of the shapes and takes pairs of
/// subsequent shapes; for each pair both shapes go through the layer (warm-started from their
/// previous Γ), the hinge loss (5.3) is back-propagated to D0 and a descent step is taken.
///
/// # Errors
/// [`GwError::TooFew`] for fewer than two shapes or mismatched labels; layer errors, among
/// them [`GwError::NotConverged`] (wrapped in [`GwError::Context`] with the epoch and shape)
/// when a warm pass's Sinkhorn projection stops before its tolerance, since the step would not
/// follow the gradient of the map.
pub fn train_siamese(
    layer: &mut MetricAlignmentLayer,
    shapes: &[LayerInput<'_>],
    labels: &[usize],
    o: &SiameseOptions,
) -> Result<SiameseHistory> {
    train_siamese_with_progress(layer, shapes, labels, o, &mut |_, _| {})
}

/// [`train_siamese`] calling `progress(epoch, mean loss)` after every epoch.
///
/// # Errors
/// As [`train_siamese`].
pub fn train_siamese_with_progress(
    layer: &mut MetricAlignmentLayer,
    shapes: &[LayerInput<'_>],
    labels: &[usize],
    o: &SiameseOptions,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<SiameseHistory> {
    if shapes.len() < 2 || labels.len() != shapes.len() {
        return Err(GwError::TooFew {
            what: "train_siamese",
            reason: format!(
                "need >= 2 shapes with one label each, got {} shapes and {} labels",
                shapes.len(),
                labels.len()
            ),
        });
    }
    let mut states: Vec<WarmState> = shapes
        .iter()
        .map(|s| layer.initial_state(s))
        .collect::<Result<_>>()?;
    let mut rng = SmallRng::seed_from_u64(o.seed);
    let mut hist = SiameseHistory::default();
    let mut order: Vec<usize> = (0..shapes.len()).collect();
    let mut best: Option<(f64, Mat<f64>, usize)> = None;
    for epoch in 0..o.epochs {
        if o.all_pairs {
            let outs: Vec<_> = shapes
                .iter()
                .zip(&states)
                .map(|(s, st)| layer.forward(s, st))
                .collect::<Result<_>>()?;
            let (r, c) = (outs[0].images.nrows(), outs[0].images.ncols());
            let mut dimg: Vec<Mat<f64>> = (0..shapes.len()).map(|_| Mat::zeros(r, c)).collect();
            let npairs = (shapes.len() * (shapes.len() - 1) / 2) as f64;
            let mut total = 0.0;
            for a in 0..shapes.len() {
                for b in a + 1..shapes.len() {
                    let (l, df, dg) = hinge_loss(
                        outs[a].images.as_ref(),
                        outs[b].images.as_ref(),
                        labels[a] == labels[b],
                        o.margin,
                    );
                    total += l / npairs;
                    for j in 0..c {
                        for i in 0..r {
                            dimg[a][(i, j)] += df[(i, j)] / npairs;
                            dimg[b][(i, j)] += dg[(i, j)] / npairs;
                        }
                    }
                }
            }
            let n0 = layer.d0().nrows();
            let mut g = Mat::<f64>::zeros(n0, n0);
            for (si, (out, di)) in outs.iter().zip(&dimg).enumerate() {
                let gs = layer
                    .backward(out, di.as_ref())
                    .map_err(|e| e.context(format!("Siamese epoch {}, shape {si}", epoch + 1)))?;
                for j in 0..n0 {
                    for i in 0..n0 {
                        g[(i, j)] += gs.d_d0[(i, j)];
                    }
                }
            }
            hist.epoch_losses.push(total);
            progress(epoch, total);
            if o.keep_best && best.as_ref().is_none_or(|b| total < b.0) {
                best = Some((total, layer.d0().to_owned(), epoch));
            }
            step(layer, &g, o)?;
            hist.steps += 1;
            for (st, out) in states.iter_mut().zip(outs) {
                *st = out.state;
            }
            continue;
        }
        order.shuffle(&mut rng);
        let mut total = 0.0;
        let mut count = 0;
        for pair in order.chunks_exact(2) {
            let (a, b) = (pair[0], pair[1]);
            let oa = layer.forward(&shapes[a], &states[a])?;
            let ob = layer.forward(&shapes[b], &states[b])?;
            let (l, df, dg) = hinge_loss(
                oa.images.as_ref(),
                ob.images.as_ref(),
                labels[a] == labels[b],
                o.margin,
            );
            total += l;
            count += 1;
            if l > 0.0 {
                let at = |e: GwError, k: usize| {
                    e.context(format!("Siamese epoch {}, shape {k}", epoch + 1))
                };
                let ga = layer.backward(&oa, df.as_ref()).map_err(|e| at(e, a))?;
                let gb = layer.backward(&ob, dg.as_ref()).map_err(|e| at(e, b))?;
                let g = Mat::from_fn(ga.d_d0.nrows(), ga.d_d0.ncols(), |i, j| {
                    ga.d_d0[(i, j)] + gb.d_d0[(i, j)]
                });
                step(layer, &g, o)?;
                hist.steps += 1;
            }
            states[a] = oa.state;
            states[b] = ob.state;
        }
        let mean = total / count.max(1) as f64;
        hist.epoch_losses.push(mean);
        progress(epoch, mean);
        if o.keep_best && best.as_ref().is_none_or(|b| mean < b.0) {
            best = Some((mean, layer.d0().to_owned(), epoch));
        }
    }
    hist.kept_epoch = o.epochs.saturating_sub(1);
    if let Some((_, d0, e)) = best {
        layer.set_d0(d0)?;
        hist.kept_epoch = e;
    }
    Ok(hist)
}

/// Mean hinge loss over all pairs of shapes with the layer's current D0, each shape mapped by a
/// fresh initial map followed by one forward pass (deterministic evaluation).
///
/// # Errors
/// Layer errors.
pub fn siamese_loss(
    layer: &MetricAlignmentLayer,
    shapes: &[LayerInput<'_>],
    labels: &[usize],
    margin: f64,
) -> Result<f64> {
    let mut imgs = Vec::with_capacity(shapes.len());
    for s in shapes {
        let st = layer.initial_state(s)?;
        imgs.push(layer.forward(s, &st)?.images);
    }
    let mut total = 0.0;
    let mut cnt = 0;
    for i in 0..shapes.len() {
        for j in i + 1..shapes.len() {
            total += hinge_loss(
                imgs[i].as_ref(),
                imgs[j].as_ref(),
                labels[i] == labels[j],
                margin,
            )
            .0;
            cnt += 1;
        }
    }
    Ok(total / cnt.max(1) as f64)
}

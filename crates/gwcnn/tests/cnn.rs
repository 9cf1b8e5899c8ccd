//! Tests of the GWCNN classifier: gradient check, kernels against naive references, learning on
//! a synthetic task (and not learning on shuffled labels), model round trip, input validation.

use noniso_gwcnn::CnnError;
use noniso_gwcnn::cnn::{
    Augment, Cnn, CnnConfig, Regularization, TrainHistory, TrainOptions, batch_norm_inference,
    batch_norm_train, conv3x3, dihedral, max_pool2x2, train,
};
use rand::rngs::SmallRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;

fn normal(rng: &mut SmallRng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

fn randn(rng: &mut SmallRng, n: usize) -> Vec<f64> {
    (0..n).map(|_| normal(rng)).collect()
}

fn tiny_cfg() -> CnnConfig {
    CnnConfig {
        in_channels: 2,
        side: 8,
        num_classes: 3,
        channels: vec![3, 4],
        hidden: 5,
        dropout: 0.3,
        seed: 7,
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

// ---------------------------------------------------------------------------------------------
// 1. Gradient check
// ---------------------------------------------------------------------------------------------

#[test]
fn gradient_matches_central_differences() {
    let mut cnn = Cnn::new(tiny_cfg()).unwrap();
    let mut rng = SmallRng::seed_from_u64(1);
    // Move away from the initial point (zero biases / β, unit γ) to a generic one.
    let p0: Vec<f64> = cnn
        .flat_parameters()
        .iter()
        .map(|p| p + 0.2 * normal(&mut rng))
        .collect();
    cnn.set_flat_parameters(&p0).unwrap();
    let n = 4;
    let images = randn(&mut rng, n * cnn.image_len());
    let labels = [0, 1, 2, 1];
    let reg = Regularization { l1: 1e-2, l2: 1e-2 };
    let seed = 42;
    let (loss, grad) = cnn.loss_and_gradient(&images, &labels, seed, &reg).unwrap();
    assert_eq!(grad.len(), cnn.num_parameters());
    assert!(loss.is_finite() && loss > 0.0);

    // The dropout seed is actually used, and the penalty is l1 Σ|w| + l2 Σw² over weights only.
    let (loss_other_seed, _) = cnn
        .loss_and_gradient(&images, &labels, seed + 1, &reg)
        .unwrap();
    assert!((loss_other_seed - loss).abs() > 1e-6);
    let (loss_noreg, _) = cnn
        .loss_and_gradient(&images, &labels, seed, &Regularization::default())
        .unwrap();
    let mut penalty = 0.0;
    let mut off = 0;
    for info in cnn.parameter_layout() {
        let len: usize = info.shape.iter().product();
        if info.is_weight {
            for &w in &p0[off..off + len] {
                penalty += reg.l1 * w.abs() + reg.l2 * w * w;
            }
        }
        off += len;
    }
    assert_eq!(off, p0.len());
    assert!(((loss - loss_noreg) - penalty).abs() < 1e-12 * penalty.max(1.0));

    let h = 1e-6;
    let mut fd = vec![0.0; p0.len()];
    let mut p = p0.clone();
    for i in 0..p0.len() {
        p[i] = p0[i] + h;
        cnn.set_flat_parameters(&p).unwrap();
        let (lp, _) = cnn.loss_and_gradient(&images, &labels, seed, &reg).unwrap();
        p[i] = p0[i] - h;
        cnn.set_flat_parameters(&p).unwrap();
        let (lm, _) = cnn.loss_and_gradient(&images, &labels, seed, &reg).unwrap();
        p[i] = p0[i];
        fd[i] = (lp - lm) / (2.0 * h);
    }
    let diff: Vec<f64> = grad.iter().zip(&fd).map(|(a, b)| a - b).collect();
    let rel = norm(&diff) / norm(&fd);
    let mut worst = (0usize, 0.0f64);
    for i in 0..fd.len() {
        let e = diff[i].abs() / (grad[i].abs().max(fd[i].abs()) + 1e-4);
        if e > worst.1 {
            worst = (i, e);
        }
    }
    println!(
        "gradient check: {} parameters, |g| = {:.3e}, relative error {rel:.3e}, worst entry {} \
         (analytic {:.6e}, fd {:.6e}, scaled error {:.3e})",
        fd.len(),
        norm(&grad),
        worst.0,
        grad[worst.0],
        fd[worst.0],
        worst.1
    );
    assert!(norm(&grad) > 1e-2, "gradient suspiciously small");
    assert!(rel < 1e-6, "relative gradient error {rel}");
    assert!(worst.1 < 1e-5, "worst entry {} error {}", worst.0, worst.1);
}

// ---------------------------------------------------------------------------------------------
// 2. Kernels
// ---------------------------------------------------------------------------------------------

#[test]
fn conv_matches_naive_loops() {
    let mut rng = SmallRng::seed_from_u64(3);
    for &(cin, cout, side) in &[(3usize, 4usize, 7usize), (1, 2, 1), (2, 5, 8)] {
        let x = randn(&mut rng, cin * side * side);
        let w = randn(&mut rng, cout * cin * 9);
        let b = randn(&mut rng, cout);
        let got = conv3x3(&x, cin, side, &w, &b, cout).unwrap();
        assert_eq!(got.len(), cout * side * side);
        let s = side as isize;
        for co in 0..cout {
            for r in 0..side {
                for c in 0..side {
                    let mut acc = b[co];
                    for ci in 0..cin {
                        for ky in 0..3isize {
                            for kx in 0..3isize {
                                let (rr, cc) = (r as isize + ky - 1, c as isize + kx - 1);
                                if rr < 0 || cc < 0 || rr >= s || cc >= s {
                                    continue;
                                }
                                let xv = x[(ci * side + rr as usize) * side + cc as usize];
                                let wv = w[((co * cin + ci) * 3 + ky as usize) * 3 + kx as usize];
                                acc += wv * xv;
                            }
                        }
                    }
                    let g = got[(co * side + r) * side + c];
                    assert!((g - acc).abs() < 1e-12, "conv mismatch {g} vs {acc}");
                }
            }
        }
    }
    assert!(conv3x3(&[0.0; 5], 1, 2, &[0.0; 9], &[0.0], 1).is_err());
}

#[test]
fn max_pool_hand_case() {
    #[rustfmt::skip]
    let x = [
        1.0, 2.0, -1.0, -3.0,
        4.0, 3.0, -2.0, -0.5,
        0.0, 9.0, 5.0, 5.0,
        8.0, 1.0, 6.0, 7.0,
        // second channel
        -1.0, -2.0, 0.0, 0.0,
        -3.0, -4.0, 0.0, 1.0,
        2.0, 2.0, 3.0, 3.0,
        2.0, 2.0, 3.0, 3.5,
    ];
    let y = max_pool2x2(&x, 2, 4).unwrap();
    assert_eq!(y, vec![4.0, -0.5, 9.0, 7.0, -1.0, 1.0, 2.0, 3.5]);
    assert!(max_pool2x2(&x, 2, 3).is_err());
    assert!(max_pool2x2(&x[..31], 2, 4).is_err());
}

#[test]
fn batch_norm_hand_cases() {
    // n = 2, two channels, plane 2: channel 0 values {1, 3, 5, 7}, channel 1 constant 2.
    let x = [1.0, 3.0, 2.0, 2.0, 5.0, 7.0, 2.0, 2.0];
    let gamma = [2.0, 3.0];
    let beta = [0.5, -1.0];
    let out = batch_norm_train(&x, 2, 2, 2, &gamma, &beta).unwrap();
    assert!((out.mean[0] - 4.0).abs() < 1e-15 && (out.mean[1] - 2.0).abs() < 1e-15);
    assert!((out.var[0] - 5.0).abs() < 1e-14 && out.var[1].abs() < 1e-15);
    let sd = (5.0f64 + 1e-5).sqrt();
    let expected = [
        2.0 * (-3.0) / sd + 0.5,
        -2.0 / sd + 0.5,
        -1.0,
        -1.0,
        2.0 * 1.0 / sd + 0.5,
        2.0 * 3.0 / sd + 0.5,
        -1.0,
        -1.0,
    ];
    for (a, b) in out.y.iter().zip(&expected) {
        assert!((a - b).abs() < 1e-13, "{a} vs {b}");
    }
    let y = batch_norm_inference(&[2.0, 0.0], 1, 1, 2, &[2.0], &[-1.0], &[1.0], &[3.0]).unwrap();
    let sd = (3.0f64 + 1e-5).sqrt();
    assert!((y[0] - (2.0 / sd - 1.0)).abs() < 1e-14);
    assert!((y[1] - (-2.0 / sd - 1.0)).abs() < 1e-14);
    assert!(batch_norm_inference(&[2.0], 1, 1, 1, &[1.0], &[0.0], &[0.0], &[-1.0]).is_err());
    assert!(batch_norm_train(&x, 2, 2, 3, &gamma, &beta).is_err());
}

#[test]
fn dihedral_transforms_form_the_group_of_the_square() {
    let (ch, s) = (2, 5);
    let mut rng = SmallRng::seed_from_u64(9);
    let base = randn(&mut rng, s * s);
    // Channel 1 is an affine function of channel 0; this survives only if both channels are
    // moved the same way.
    let mut x = base.clone();
    x.extend(base.iter().map(|v| 2.0 * v + 1.0));
    let all: Vec<Vec<f64>> = (0..8).map(|t| dihedral(&x, ch, s, t).unwrap()).collect();
    assert_eq!(all[0], x, "t = 0 is the identity");
    for a in 0..8 {
        for b in 0..a {
            assert_ne!(all[a], all[b], "transforms {a} and {b} coincide");
        }
        for i in 0..s * s {
            assert_eq!(all[a][s * s + i], 2.0 * all[a][i] + 1.0);
        }
    }
    // t = 1: out[r][c] = in[c][s−1−r].
    for r in 0..s {
        for c in 0..s {
            assert_eq!(all[1][r * s + c], x[c * s + (s - 1 - r)]);
        }
    }
    // rot90⁴ = id, mirror² = id.
    let mut y = x.clone();
    for k in 0..4 {
        if k > 0 {
            assert_ne!(y, x);
        }
        y = dihedral(&y, ch, s, 1).unwrap();
    }
    assert_eq!(y, x);
    let m = dihedral(&dihedral(&x, ch, s, 4).unwrap(), ch, s, 4).unwrap();
    assert_eq!(m, x);
    // Closure: composing any two is one of the eight; each row of the table is a permutation.
    for a in 0..8 {
        let mut seen = [false; 8];
        for b in 0..8 {
            let comp = dihedral(&all[a], ch, s, b).unwrap();
            let c = all
                .iter()
                .position(|t| *t == comp)
                .unwrap_or_else(|| panic!("{b} ∘ {a} is not a symmetry"));
            assert!(!seen[c]);
            seen[c] = true;
        }
    }
    assert!(dihedral(&x, ch, s, 8).is_err());
}

// ---------------------------------------------------------------------------------------------
// 3. Learning
// ---------------------------------------------------------------------------------------------

const SIDE: usize = 16;

/// Two channels: stripes whose orientation (0°, 60°, 120° ± 8°) is the class, with random
/// frequency and phase, plus a class-independent Gaussian blob at a random position; both with
/// noise.
fn synthetic_image(class: usize, rng: &mut SmallRng, out: &mut Vec<f64>) {
    let theta = class as f64 * PI / 3.0 + rng.random_range(-0.15..0.15);
    let k = rng.random_range(0.7..1.0);
    let phi = rng.random_range(0.0..2.0 * PI);
    let (cx, cy) = (rng.random_range(3.0..13.0), rng.random_range(3.0..13.0));
    let (ct, st) = (theta.cos(), theta.sin());
    let start = out.len();
    out.resize(start + 2 * SIDE * SIDE, 0.0);
    for r in 0..SIDE {
        for c in 0..SIDE {
            let (x, y) = (c as f64, r as f64);
            out[start + r * SIDE + c] = (k * (x * ct + y * st) + phi).cos() + 0.3 * normal(rng);
            out[start + SIDE * SIDE + r * SIDE + c] =
                (-((x - cx).powi(2) + (y - cy).powi(2)) / 12.5).exp() + 0.3 * normal(rng);
        }
    }
}

fn synthetic_set(per_class: usize, seed: u64) -> (Vec<f64>, Vec<usize>) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut labels: Vec<usize> = (0..3 * per_class).map(|i| i % 3).collect();
    labels.shuffle(&mut rng);
    let mut images = Vec::new();
    for &l in &labels {
        synthetic_image(l, &mut rng, &mut images);
    }
    (images, labels)
}

fn accuracy(pred: &[usize], labels: &[usize]) -> f64 {
    pred.iter().zip(labels).filter(|(a, b)| a == b).count() as f64 / labels.len() as f64
}

fn learning_cfg() -> CnnConfig {
    CnnConfig {
        in_channels: 2,
        side: SIDE,
        num_classes: 3,
        hidden: 64,
        seed: 5,
        ..CnnConfig::default()
    }
}

fn learning_opts() -> TrainOptions {
    let mut o = TrainOptions::default();
    o.epochs = 30;
    o.seed = 11;
    o
}

#[test]
fn learns_stripe_orientation_and_not_shuffled_labels() {
    let (train_x, train_y) = synthetic_set(30, 100);
    let (test_x, test_y) = synthetic_set(20, 200);
    let opts = learning_opts();

    let mut cnn = Cnn::new(learning_cfg()).unwrap();
    let before = accuracy(&cnn.classify(&test_x, test_y.len()).unwrap(), &test_y);
    let mut calls = 0;
    let hist = train(
        &mut cnn,
        &train_x,
        &train_y,
        &opts,
        &mut |e, h: &TrainHistory| {
            assert_eq!(e, calls);
            assert_eq!(h.epoch_loss.len(), e + 1);
            calls += 1;
        },
    )
    .unwrap();
    assert_eq!(calls, opts.epochs);
    assert_eq!(hist.epoch_loss.len(), opts.epochs);
    let acc = accuracy(&cnn.classify(&test_x, test_y.len()).unwrap(), &test_y);
    println!(
        "true labels: held-out accuracy {before:.3} → {acc:.3}; loss {:.3} → {:.3}; data loss \
         {:.3} → {:.3}; train accuracy {:.3} → {:.3}",
        hist.epoch_loss[0],
        hist.epoch_loss[opts.epochs - 1],
        hist.epoch_data_loss[0],
        hist.epoch_data_loss[opts.epochs - 1],
        hist.epoch_accuracy[0],
        hist.epoch_accuracy[opts.epochs - 1]
    );
    assert!(acc >= 0.9, "held-out accuracy {acc}");
    let (first, last) = (
        hist.epoch_data_loss[0],
        hist.epoch_data_loss[opts.epochs - 1],
    );
    assert!(last < 0.5 * first, "data loss {first} → {last}");
    assert!(hist.epoch_loss[opts.epochs - 1] < hist.epoch_loss[0]);

    // Same images, permuted labels: nothing generalisable to learn.
    let mut shuffled = train_y.clone();
    shuffled.shuffle(&mut SmallRng::seed_from_u64(77));
    let mut cnn_s = Cnn::new(learning_cfg()).unwrap();
    let hist_s = train(&mut cnn_s, &train_x, &shuffled, &opts, &mut |_, _| {}).unwrap();
    let acc_s = accuracy(&cnn_s.classify(&test_x, test_y.len()).unwrap(), &test_y);
    println!(
        "shuffled labels: held-out accuracy {acc_s:.3}; data loss {:.3} → {:.3}",
        hist_s.epoch_data_loss[0],
        hist_s.epoch_data_loss[opts.epochs - 1]
    );
    assert!(
        acc_s <= 0.6,
        "held-out accuracy with shuffled labels {acc_s}"
    );
}

// ---------------------------------------------------------------------------------------------
// 4. Model arrays, inference mode
// ---------------------------------------------------------------------------------------------

#[test]
fn named_arrays_round_trip_and_errors() {
    let cfg = tiny_cfg();
    let mut cnn = Cnn::new(cfg.clone()).unwrap();
    let mut rng = SmallRng::seed_from_u64(4);
    let n = 12;
    let images = randn(&mut rng, n * cnn.image_len());
    let labels: Vec<usize> = (0..n).map(|i| i % 3).collect();
    let mut opts = TrainOptions::default();
    opts.epochs = 2;
    opts.batch_size = 4;
    let untrained = cnn.to_named_arrays();
    train(&mut cnn, &images, &labels, &opts, &mut |_, _| {}).unwrap();
    let arrays = cnn.to_named_arrays();
    // Training moved the running statistics away from (0, 1).
    let rm = arrays.iter().find(|a| a.0 == "bn0.running_mean").unwrap();
    assert!(rm.2.iter().any(|v| v.abs() > 1e-3));
    assert_ne!(arrays, untrained);
    let names: Vec<&str> = arrays.iter().map(|a| a.0.as_str()).collect();
    for name in [
        "conv0.weight",
        "conv1.bias",
        "bn1.gamma",
        "bn1.beta",
        "bn1.running_var",
        "fc1.weight",
        "fc2.bias",
    ] {
        assert!(names.contains(&name), "{name} missing from {names:?}");
    }
    let total: usize = arrays.iter().map(|a| a.2.len()).sum();
    assert_eq!(total, cnn.num_parameters() + 2 * (3 + 4));

    let back = Cnn::from_named_arrays(cfg.clone(), &arrays).unwrap();
    let (l0, d0) = cnn.predict(&images, n).unwrap();
    let (l1, d1) = back.predict(&images, n).unwrap();
    assert_eq!(l0, l1);
    assert_eq!(d0, d1);
    assert_eq!(back.flat_parameters(), cnn.flat_parameters());
    // Also through JSON (serde_json's default float parser may be off by one ulp, so this
    // comparison has a tolerance).
    let json = serde_json::to_string(&arrays).unwrap();
    let parsed: Vec<(String, Vec<usize>, Vec<f64>)> = serde_json::from_str(&json).unwrap();
    let back2 = Cnn::from_named_arrays(cfg.clone(), &parsed).unwrap();
    for (a, b) in back2.predict(&images, n).unwrap().0.iter().zip(&l0) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
    }
    let cfg_json = serde_json::to_string(&cfg).unwrap();
    assert_eq!(serde_json::from_str::<CnnConfig>(&cfg_json).unwrap(), cfg);

    let missing: Vec<_> = arrays
        .iter()
        .filter(|a| a.0 != "bn1.running_var")
        .cloned()
        .collect();
    let err = Cnn::from_named_arrays(cfg.clone(), &missing).unwrap_err();
    assert!(err.to_string().contains("bn1.running_var"), "{err}");
    let mut bad = arrays.clone();
    let i = bad.iter().position(|a| a.0 == "fc1.weight").unwrap();
    bad[i].1 = vec![bad[i].1[1], bad[i].1[0]];
    let err = Cnn::from_named_arrays(cfg.clone(), &bad).unwrap_err();
    assert!(err.to_string().contains("fc1.weight"), "{err}");
    let mut nan = arrays.clone();
    nan[0].2[3] = f64::NAN;
    assert!(matches!(
        Cnn::from_named_arrays(cfg.clone(), &nan),
        Err(CnnError::NonFinite { .. })
    ));
    // A different architecture does not accept these arrays.
    let other = CnnConfig {
        hidden: 6,
        ..cfg.clone()
    };
    assert!(Cnn::from_named_arrays(other, &arrays).is_err());

    // Inference mode is per image: a batch gives the same rows as single images, and
    // descriptors are the (non-negative) penultimate activations.
    let per = cnn.image_len();
    for i in [0, 5, 11] {
        let (li, di) = cnn.predict(&images[i * per..(i + 1) * per], 1).unwrap();
        assert_eq!(li, l0[i * 3..(i + 1) * 3]);
        assert_eq!(di, d0[i * 5..(i + 1) * 5]);
    }
    assert!(d0.iter().all(|&v| v >= 0.0));
    let classes = cnn.classify(&images, n).unwrap();
    for i in 0..n {
        let row = &l0[i * 3..(i + 1) * 3];
        assert!(row.iter().all(|&v| v <= row[classes[i]]));
    }
}

#[test]
fn invalid_inputs_are_errors() {
    let cnn = Cnn::new(tiny_cfg()).unwrap();
    let per = cnn.image_len();
    let reg = Regularization::default();
    let mut images = vec![0.5; 2 * per];
    assert!(matches!(
        cnn.predict(&images[..per + 1], 1),
        Err(CnnError::Shape { .. })
    ));
    assert!(matches!(
        cnn.loss_and_gradient(&images, &[0], 0, &reg),
        Err(CnnError::Shape { .. })
    ));
    assert!(matches!(
        cnn.loss_and_gradient(&images, &[0, 3], 0, &reg),
        Err(CnnError::InvalidArgument { .. })
    ));
    assert!(cnn.loss_and_gradient(&[], &[], 0, &reg).is_err());
    assert!(
        cnn.loss_and_gradient(&images, &[0, 1], 0, &Regularization { l1: -1.0, l2: 0.0 })
            .is_err()
    );
    images[per + 9] = f64::NAN;
    let err = cnn.predict(&images, 2).unwrap_err();
    assert!(matches!(err, CnnError::NonFinite { .. }));
    assert!(err.to_string().contains("image 1"), "{err}");
    assert_eq!(cnn.predict(&[], 0).unwrap(), (vec![], vec![]));

    for bad in [
        CnnConfig {
            side: 12,
            ..CnnConfig::default()
        },
        CnnConfig {
            side: 4,
            ..CnnConfig::default()
        },
        CnnConfig {
            dropout: 1.0,
            ..CnnConfig::default()
        },
        CnnConfig {
            num_classes: 1,
            ..CnnConfig::default()
        },
        CnnConfig {
            channels: vec![16, 0],
            ..CnnConfig::default()
        },
        CnnConfig {
            in_channels: 0,
            ..CnnConfig::default()
        },
    ] {
        assert!(
            matches!(Cnn::new(bad.clone()), Err(CnnError::InvalidArgument { .. })),
            "{bad:?} accepted"
        );
    }
    let mut cnn = cnn;
    assert!(cnn.set_flat_parameters(&[0.0; 3]).is_err());
    let mut opts = TrainOptions::default();
    opts.batch_size = 0;
    let good = vec![0.5; 2 * per];
    assert!(train(&mut cnn, &good, &[0, 1], &opts, &mut |_, _| {}).is_err());
    let mut opts = TrainOptions::default();
    opts.learning_rate = f64::NAN;
    assert!(train(&mut cnn, &good, &[0, 1], &opts, &mut |_, _| {}).is_err());
}

// ---------------------------------------------------------------------------------------------
// Augmentation and timing (printed, not asserted)
// ---------------------------------------------------------------------------------------------

#[test]
fn default_config_epoch_and_augmentation() {
    let cnn0 = Cnn::new(CnnConfig::default()).unwrap();
    let mut rng = SmallRng::seed_from_u64(8);
    let n = 80;
    let images = randn(&mut rng, n * cnn0.image_len());
    let labels: Vec<usize> = (0..n).map(|i| i % 2).collect();
    let mut opts = TrainOptions::default();
    opts.epochs = 1;

    let mut cnn = cnn0.clone();
    let t0 = std::time::Instant::now();
    let hist = train(&mut cnn, &images, &labels, &opts, &mut |_, _| {}).unwrap();
    let dt = t0.elapsed();
    println!(
        "one epoch, default config ({} parameters), {n} images 3×32×32, batch 16: {:.3} s",
        cnn.num_parameters(),
        dt.as_secs_f64()
    );
    assert_eq!(hist.epoch_loss.len(), 1);
    assert!(hist.epoch_loss[0].is_finite());

    // Same seed, dihedral augmentation on: a different training trajectory.
    let mut cnn_aug = cnn0.clone();
    opts.augment = Augment::Dihedral;
    train(&mut cnn_aug, &images, &labels, &opts, &mut |_, _| {}).unwrap();
    assert_ne!(cnn_aug.flat_parameters(), cnn.flat_parameters());
    // And training is deterministic given the seeds.
    let mut cnn_aug2 = cnn0.clone();
    train(&mut cnn_aug2, &images, &labels, &opts, &mut |_, _| {}).unwrap();
    assert_eq!(cnn_aug2.flat_parameters(), cnn_aug.flat_parameters());
}

#[test]
fn feature_maps_feed_the_descriptor_exactly() {
    let cnn = Cnn::new(tiny_cfg()).unwrap();
    let mut rng = SmallRng::seed_from_u64(31);
    let img = randn(&mut rng, 2 * 8 * 8);
    let maps = cnn.feature_maps(&img).unwrap();
    assert_eq!(maps.len(), 2);
    assert_eq!((maps[0].channels, maps[0].side), (3, 8));
    assert_eq!((maps[1].channels, maps[1].side), (4, 4));
    assert!(maps.iter().all(|m| m.data.iter().all(|v| *v >= 0.0)));
    assert!(maps[0].data.iter().any(|v| *v > 0.0));
    // Pool the last map and apply fc1 + ReLU by hand: this is the retrieval descriptor.
    let last = &maps[1];
    let pooled = max_pool2x2(&last.data, last.channels, last.side).unwrap();
    let arrays = cnn.to_named_arrays();
    let get = |name: &str| {
        arrays
            .iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, _, v)| v.clone())
            .unwrap()
    };
    let (w, b) = (get("fc1.weight"), get("fc1.bias"));
    let h = b.len();
    let desc: Vec<f64> = (0..h)
        .map(|j| {
            let s: f64 = (0..pooled.len())
                .map(|i| w[j * pooled.len() + i] * pooled[i])
                .sum();
            (s + b[j]).max(0.0)
        })
        .collect();
    let (_, want) = cnn.predict(&img, 1).unwrap();
    for (a, b) in desc.iter().zip(&want) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
    // Another image gives other maps; a wrong length is refused.
    let other = randn(&mut rng, 2 * 8 * 8);
    assert_ne!(cnn.feature_maps(&other).unwrap()[0], maps[0]);
    assert!(cnn.feature_maps(&img[1..]).is_err());
}

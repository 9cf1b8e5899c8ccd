//! Classification accuracy, confusion matrices and retrieval mean average precision (the
//! measures of Tables 5.1–5.3).

/// Fraction of `predicted[i] == truth[i]` (NaN for empty input).
pub fn accuracy(predicted: &[usize], truth: &[usize]) -> f64 {
    assert_eq!(predicted.len(), truth.len(), "accuracy: length mismatch");
    if truth.is_empty() {
        return f64::NAN;
    }
    predicted.iter().zip(truth).filter(|(a, b)| a == b).count() as f64 / truth.len() as f64
}

/// Confusion matrix `m[true][predicted]` over `n_classes` classes.
pub fn confusion(predicted: &[usize], truth: &[usize], n_classes: usize) -> Vec<Vec<usize>> {
    let mut m = vec![vec![0; n_classes]; n_classes];
    for (&p, &t) in predicted.iter().zip(truth) {
        if p < n_classes && t < n_classes {
            m[t][p] += 1;
        }
    }
    m
}

/// Average precision of one ranked list of relevance flags: the mean, over the relevant items,
/// of the precision at their rank; `None` if nothing is relevant.
pub fn average_precision(relevant_in_rank_order: &[bool]) -> Option<f64> {
    let mut hits = 0usize;
    let mut sum = 0.0;
    for (r, &rel) in relevant_in_rank_order.iter().enumerate() {
        if rel {
            hits += 1;
            sum += hits as f64 / (r + 1) as f64;
        }
    }
    (hits > 0).then(|| sum / hits as f64)
}

/// Retrieval mean average precision: each query (index into `descriptors`, rows of length
/// `dim`) ranks the `database` items other than itself by Euclidean distance of descriptors
/// (ties broken by index), an item being relevant when it has the query's label; the mean of
/// the queries' average precisions (queries without any relevant item are skipped). Returns
/// (mAP, number of queries used).
pub fn mean_average_precision(
    descriptors: &[f64],
    dim: usize,
    labels: &[usize],
    queries: &[usize],
    database: &[usize],
) -> (f64, usize) {
    let row = |i: usize| &descriptors[i * dim..(i + 1) * dim];
    let mut total = 0.0;
    let mut used = 0usize;
    for &q in queries {
        let mut cand: Vec<(f64, usize)> = database
            .iter()
            .filter(|&&j| j != q)
            .map(|&j| {
                let d: f64 = row(q)
                    .iter()
                    .zip(row(j))
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                (d, j)
            })
            .collect();
        cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let rel: Vec<bool> = cand.iter().map(|&(_, j)| labels[j] == labels[q]).collect();
        if let Some(ap) = average_precision(&rel) {
            total += ap;
            used += 1;
        }
    }
    (
        if used > 0 {
            total / used as f64
        } else {
            f64::NAN
        },
        used,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn average_precision_hand_cases() {
        // Relevant at ranks 1, 3: (1/1 + 2/3)/2.
        let ap = average_precision(&[true, false, true, false]).unwrap();
        assert!((ap - (1.0 + 2.0 / 3.0) / 2.0).abs() < 1e-15);
        assert_eq!(average_precision(&[false, false]), None);
        assert_eq!(average_precision(&[true, true]), Some(1.0));
    }

    #[test]
    fn map_is_one_for_separated_classes_and_lower_when_mixed() {
        // 1-D descriptors: class 0 near 0, class 1 near 10.
        let d = [0.0, 0.1, 0.2, 10.0, 10.1, 10.2];
        let l = [0, 0, 0, 1, 1, 1];
        let all: Vec<usize> = (0..6).collect();
        let (m, used) = mean_average_precision(&d, 1, &l, &all, &all);
        assert_eq!(used, 6);
        assert!((m - 1.0).abs() < 1e-15);
        // Swap two labels: query 0 ranks 1 (rel), 2 (not), 3.. -> AP < 1.
        let l2 = [0, 0, 1, 0, 1, 1];
        let (m2, _) = mean_average_precision(&d, 1, &l2, &all, &all);
        assert!(m2 < 0.9, "{m2}");
        // Query 0 by hand: ranking 1, 2, 3, 4, 5 with relevance [T, F, T, F, F]: (1 + 2/3)/2.
        let (m0, _) = mean_average_precision(&d, 1, &l2, &[0], &all);
        assert!((m0 - (1.0 + 2.0 / 3.0) / 2.0).abs() < 1e-15);
    }

    #[test]
    fn accuracy_and_confusion() {
        assert_eq!(accuracy(&[0, 1, 1], &[0, 1, 0]), 2.0 / 3.0);
        let c = confusion(&[0, 1, 1], &[0, 1, 0], 2);
        assert_eq!(c, vec![vec![1, 1], vec![0, 1]]);
    }
}

//! Non-dominated sets of two or three minimized objectives, sort-based: O(N log N) time
//! and O(N) memory.
//!
//! Definitions. Point p dominates q when p is no worse in every objective and better in
//! at least one. The front is the set of points no point dominates. Hence duplicates (equal
//! in every objective) never dominate each other: all copies of a non-dominated point are on
//! the front. Points with a NaN objective are never on the front and dominate nothing.
//!
//! ## Reference
//!
//! Kung, Luccio & Preparata (1975), "On finding the maxima of a set of vectors", J. ACM 22:
//! the two-objective scan and the three-objective sweep over a staircase.

use std::cmp::Ordering;
use std::collections::BTreeMap;

/// The order of objective values: `total_cmp` with -0 and +0 equal (NaN never gets here).
fn cmp(a: f64, b: f64) -> Ordering {
    (a + 0.0).total_cmp(&(b + 0.0))
}

/// `f64` ordered by [`cmp`], for the staircase's keys.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key(f64);

impl Eq for Key {}

impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Key {
    fn cmp(&self, other: &Self) -> Ordering {
        cmp(self.0, other.0)
    }
}

/// The indices of the non-dominated points of `points` (each a slice of 2 or 3
/// objectives, all minimized), in increasing order.
///
/// # Panics
///
/// Never on data; an objective count other than 2 or 3 returns an empty front.
pub fn front<const D: usize>(points: &[[f64; D]]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].iter().all(|v| !v.is_nan()))
        .collect();
    order.sort_unstable_by(|&a, &b| {
        let (pa, pb) = (&points[a], &points[b]);
        pa.iter()
            .zip(pb)
            .map(|(x, y)| cmp(*x, *y))
            .find(|o| o.is_ne())
            .unwrap_or(Ordering::Equal)
            .then(a.cmp(&b))
    });
    let mut on_front = match D {
        2 => front2(points, &order),
        3 => front3(points, &order),
        _ => Vec::new(),
    };
    on_front.sort_unstable();
    on_front
}

/// Two objectives, `order` sorted lexicographically: a point is on the front when its
/// second objective is below that of every point with a smaller first objective and no
/// larger than that of its equals in the first (the minimum of its group).
fn front2<const D: usize>(points: &[[f64; D]], order: &[usize]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut best = f64::INFINITY; // least f2 over strictly smaller f1
    let mut any = false;
    let mut g = 0;
    while g < order.len() {
        let f1 = points[order[g]][0];
        let mut end = g;
        while end < order.len() && cmp(points[order[end]][0], f1).is_eq() {
            end += 1;
        }
        // Sorted by f2 inside the group: its minimum comes first.
        let group_min = points[order[g]][1];
        if !any || cmp(group_min, best).is_lt() {
            for &i in &order[g..end] {
                if cmp(points[i][1], group_min).is_eq() {
                    out.push(i);
                }
            }
        }
        if !any || cmp(group_min, best).is_lt() {
            best = group_min;
        }
        any = true;
        g = end;
    }
    out
}

/// Three objectives: a sweep in the first objective over a staircase of the (f2, f3)
/// front of all points with a strictly smaller first objective.
fn front3<const D: usize>(points: &[[f64; D]], order: &[usize]) -> Vec<usize> {
    let mut out = Vec::new();
    // f2 -> least f3; keys increase while values strictly decrease.
    let mut stair: BTreeMap<Key, f64> = BTreeMap::new();
    let dominated_by_stair = |stair: &BTreeMap<Key, f64>, f2: f64, f3: f64| {
        stair
            .range(..=Key(f2))
            .next_back()
            .is_some_and(|(_, &s3)| cmp(s3, f3).is_le())
    };
    let mut g = 0;
    let mut group: Vec<usize> = Vec::new();
    while g < order.len() {
        let f1 = points[order[g]][0];
        let mut end = g;
        while end < order.len() && cmp(points[order[end]][0], f1).is_eq() {
            end += 1;
        }
        // Inside the group (equal f1, sorted by f2 then f3), the 2-D rule in (f2, f3);
        // against earlier groups, weak dominance in (f2, f3) suffices since f1 is smaller.
        group.clear();
        let mut best = f64::INFINITY;
        let mut any = false;
        let mut h = g;
        while h < end {
            let f2 = points[order[h]][1];
            let mut stop = h;
            while stop < end && cmp(points[order[stop]][1], f2).is_eq() {
                stop += 1;
            }
            let min3 = points[order[h]][2];
            if !any || cmp(min3, best).is_lt() {
                for &i in &order[h..stop] {
                    if cmp(points[i][2], min3).is_eq() && !dominated_by_stair(&stair, f2, min3) {
                        group.push(i);
                    }
                }
                best = min3;
            }
            any = true;
            h = stop;
        }
        for &i in &group {
            insert(&mut stair, points[i][1], points[i][2]);
            out.push(i);
        }
        g = end;
    }
    out
}

/// Adds (f2, f3) to the staircase and removes what it dominates.
fn insert(stair: &mut BTreeMap<Key, f64>, f2: f64, f3: f64) {
    if let Some((_, &s3)) = stair.range(..=Key(f2)).next_back() {
        if cmp(s3, f3).is_le() {
            return;
        }
    }
    let doomed: Vec<Key> = stair
        .range(Key(f2)..)
        .take_while(|(_, &s3)| cmp(s3, f3).is_ge())
        .map(|(k, _)| *k)
        .collect();
    for k in doomed {
        stair.remove(&k);
    }
    stair.insert(Key(f2), f3);
}

/// The front by definition, O(N^2): the oracle of the tests.
pub fn front_brute_force<const D: usize>(points: &[[f64; D]]) -> Vec<usize> {
    let dominates = |p: &[f64; D], q: &[f64; D]| {
        p.iter().zip(q).all(|(a, b)| a <= b) && p.iter().zip(q).any(|(a, b)| a < b)
    };
    (0..points.len())
        .filter(|&i| {
            points[i].iter().all(|v| !v.is_nan())
                && !(0..points.len()).any(|j| {
                    points[j].iter().all(|v| !v.is_nan()) && dominates(&points[j], &points[i])
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_objectives_with_ties_and_duplicates() {
        let p = [
            [1.0, 5.0],
            [1.0, 5.0],
            [1.0, 6.0],
            [2.0, 4.0],
            [2.0, 5.0],
            [3.0, 4.0],
            [0.5, 9.0],
        ];
        // Duplicates 0 and 1 both stay; 2 is dominated by 0; 4 by 3 and 0; 5 by 3 (equal f2,
        // larger f1).
        assert_eq!(front(&p), vec![0, 1, 3, 6]);
        assert_eq!(front(&p), front_brute_force(&p));
    }

    #[test]
    fn three_objectives_with_ties() {
        let p = [
            [1.0, 1.0, 1.0],
            [1.0, 1.0, 1.0],
            [1.0, 1.0, 2.0],
            [0.0, 2.0, 2.0],
            [2.0, 0.0, 3.0],
            [2.0, 1.0, 1.0],
            [0.0, 2.0, 1.5],
        ];
        assert_eq!(front(&p), vec![0, 1, 4, 6]);
        assert_eq!(front(&p), front_brute_force(&p));
    }

    #[test]
    fn nan_is_never_on_the_front() {
        let p = [[f64::NAN, 0.0], [1.0, 1.0]];
        assert_eq!(front(&p), vec![1]);
        assert!(front::<2>(&[]).is_empty());
    }
}

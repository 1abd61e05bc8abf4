//! A W2 bead whose boundary to the earlier bead is weak by nature (an earlier bead about as
//! bright as the new one's toe, step 8b): where the filter rejects a reading, the boundary
//! is what failed far more often than the free edge, a strong step that the bead's other
//! frames place well. Such a reading is written as its free edge with the filtered width
//! (`one_edge`, as a faint edge's frame is), where
//! - the bead's boundary is weak by nature: more than half of its latest `queue_size`
//!   accepted readings were laid across a weak step, and this one is (a plume's rim or a
//!   covered bead across a strong boundary's recording is not this case), keeping at most
//!   [`WEAK_BOUNDARY_MAX_SHARE`] of its contrast along its line at C0 (a boundary side under
//!   a plume is not);
//! - the free edge lies within [`FREE_EDGE_TOLERANCE_SHARE`] of `outlier_tolerance_mm` of
//!   its place in the bead's latest accepted reading (the edge itself is where it was).
//!
//! The rejected reading still goes to the filter (a sustained change of the width must reach
//! it), and the row is written as the free edge's only if the filter's verdict stands.

use crate::vision::contrast::OneEdge;
use crate::vision::filter::{MeasurementFilter, Verdict};
use crate::vision::previous_bead::BeadSide;
use crate::vision::Measurement;
use std::collections::VecDeque;

/// How far the free edge may lie from its place in the latest accepted reading, as a share
/// of the filter's `outlier_tolerance_mm` (0.25 mm at the default 0.5 mm: 0.56 px on the NIT
/// camera, 4.5 px on the Xiris).
pub const FREE_EDGE_TOLERANCE_SHARE: f64 = 0.5;

/// The most of its contrast along its line that a rejected reading's weak boundary may keep at
/// C0 (step 9b's local share) for the free edge to stand in. Beside an earlier bead as bright
/// as the new one the boundary's step is the two beads' difference, which grows away from C0
/// with the new bead's glow: it keeps 0.1 to 0.4 at C0 on the NIT camera at 100 %. A boundary
/// side under a plume steps as much at C0 as along the line or more (1 to 4.4 measured): the
/// plume's rim, not the beads'.
pub const WEAK_BOUNDARY_MAX_SHARE: f64 = 0.7;

/// The bead's accepted W2 readings so far, for [`FreeEdgeFallback::judge`].
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FreeEdgeFallback {
    /// The free edge of the latest accepted reading, frame px.
    last_free_px: Option<[f64; 2]>,
    /// Whether each of the latest accepted readings (at most `queue_size`) was laid across a
    /// weak boundary, newest last.
    weak: VecDeque<bool>,
}

impl FreeEdgeFallback {
    /// Takes the filter's `verdict` on `m`, a W2 reading with the earlier bead on `side`: an
    /// accepted one is remembered; for an outlier, the free edge that stands in for it
    /// (laid across the bead with [`OneEdge::with_width`] by the caller) where the module's
    /// conditions hold.
    pub fn judge(
        &mut self,
        side: BeadSide,
        m: &Measurement,
        verdict: Verdict,
        filter: &MeasurementFilter,
        mm_per_px: f64,
    ) -> Option<OneEdge> {
        // P1 is on the −n side, the traveller's right: an earlier bead on the left leaves it free.
        let free = m.edge(side == BeadSide::Left)?;
        match verdict {
            Verdict::Valid | Verdict::Started | Verdict::NewNormal => {
                self.remember(&free, m.weak_boundary_share.is_some(), filter.params().queue_size);
                None
            }
            Verdict::Held => None,
            Verdict::Outlier => self.stands_in(&free, m, filter, mm_per_px).then_some(free),
        }
    }

    /// An accepted reading's free edge and whether its boundary was weak, kept for the latest
    /// `queue_size` readings.
    fn remember(&mut self, free: &OneEdge, weak_boundary: bool, queue_size: usize) {
        self.last_free_px = Some([free.point.x, free.point.y]);
        self.weak.push_back(weak_boundary);
        while self.weak.len() > queue_size {
            self.weak.pop_front();
        }
    }

    /// Whether the free edge `free` of the rejected reading `m` stands in for it: the
    /// module's conditions.
    fn stands_in(&self, free: &OneEdge, m: &Measurement, filter: &MeasurementFilter, mm_per_px: f64) -> bool {
        let params = filter.params();
        let weak_readings = self.weak.iter().filter(|&&w| w).count();
        let weak_by_nature = m.weak_boundary_share.is_some_and(|share| share <= WEAK_BOUNDARY_MAX_SHARE)
            && 2 * weak_readings > params.queue_size;
        let in_place = self.last_free_px.is_some_and(|[x, y]| {
            (free.point.x - x).hypot(free.point.y - y) * mm_per_px
                <= FREE_EDGE_TOLERANCE_SHARE * params.outlier_tolerance_mm
        });
        weak_by_nature && in_place
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::grid::PointPx;
    use crate::vision::codec::BlockJumps;
    use crate::vision::filter::FilterParams;

    /// A W2 reading on a horizontal measuring line: P1 (the right edge) at `p1_x`, `width_px`
    /// wide, 0.1 mm/px, its boundary keeping 0.3 of its contrast at C0.
    fn reading(p1_x: f64, width_px: f64, weak_boundary: bool) -> Measurement {
        Measurement {
            width_px,
            width_mm: 0.1 * width_px,
            p1: PointPx::new(p1_x, 50.0),
            p2: PointPx::new(p1_x + width_px, 50.0),
            center: PointPx::new(p1_x + 0.5 * width_px, 50.0),
            refined: true,
            width_u_px: 0.1,
            bend_u_px: 0.0,
            edge_u_px: [0.06, 0.08],
            weak_boundary_share: weak_boundary.then_some(0.3),
            block_jumps: BlockJumps::default(),
        }
    }

    fn filter() -> MeasurementFilter {
        MeasurementFilter::new(FilterParams::default())
    }

    /// `n` accepted readings with the earlier bead on `side`, `weak` of them (the latest)
    /// across a weak boundary.
    fn accepted_on(side: BeadSide, n: usize, weak: usize) -> FreeEdgeFallback {
        let mut f = FreeEdgeFallback::default();
        for i in 0..n {
            assert!(f.judge(side, &reading(10.0, 60.0, i >= n - weak), Verdict::Valid, &filter(), 0.1).is_none());
        }
        f
    }

    fn accepted(n: usize, weak: usize) -> FreeEdgeFallback {
        accepted_on(BeadSide::Left, n, weak)
    }

    #[test]
    fn a_rejected_reading_across_a_weak_boundary_keeps_its_free_edge() {
        let mut f = accepted(10, 10);
        // The boundary read 1.7 mm out: the free edge stands.
        let edge = f.judge(BeadSide::Left, &reading(10.5, 77.0, true), Verdict::Outlier, &filter(), 0.1).unwrap();
        assert_eq!((edge.point, edge.is_p1, edge.u_px), (PointPx::new(10.5, 50.0), true, 0.06));
        assert!((edge.inward.x - 1.0).abs() < 1e-12 && edge.inward.y.abs() < 1e-12);
        // With the earlier bead on the right the free edge is P2, looking back across.
        let mut f = accepted_on(BeadSide::Right, 10, 10);
        let edge = f.judge(BeadSide::Right, &reading(1.0, 69.0, true), Verdict::Outlier, &filter(), 0.1).unwrap();
        assert_eq!((edge.point, edge.is_p1, edge.u_px), (PointPx::new(70.0, 50.0), false, 0.08));
        assert!((edge.inward.x + 1.0).abs() < 1e-12);
    }

    #[test]
    fn only_a_boundary_weak_by_nature_with_its_free_edge_in_place_stands_in() {
        let outlier =
            |f: &mut FreeEdgeFallback, m: Measurement| f.judge(BeadSide::Left, &m, Verdict::Outlier, &filter(), 0.1);
        // This reading's boundary strong, or too few of the bead's weak: not this case.
        assert!(outlier(&mut accepted(10, 10), reading(10.0, 77.0, false)).is_none());
        // A boundary that steps as much at C0 as along its line (a plume's rim): not this case.
        let rim = Measurement { weak_boundary_share: Some(1.0), ..reading(10.0, 77.0, true) };
        assert!(outlier(&mut accepted(10, 10), rim).is_none());
        let weak = Measurement { weak_boundary_share: Some(WEAK_BOUNDARY_MAX_SHARE), ..reading(10.0, 77.0, true) };
        assert!(outlier(&mut accepted(10, 10), weak).is_some());
        assert!(outlier(&mut accepted(10, 5), reading(10.0, 77.0, true)).is_none());
        assert!(outlier(&mut accepted(10, 6), reading(10.0, 77.0, true)).is_some());
        // The free edge moved by more than 0.25 mm (2.5 px here): not where it was.
        assert!(outlier(&mut accepted(10, 10), reading(12.6, 77.0, true)).is_none());
        assert!(outlier(&mut accepted(10, 10), reading(12.4, 77.0, true)).is_some());
        // No accepted reading yet, or one the warm-up holds: nothing to stand on.
        assert!(outlier(&mut FreeEdgeFallback::default(), reading(10.0, 77.0, true)).is_none());
        let mut f = accepted(10, 10);
        assert!(f.judge(BeadSide::Left, &reading(10.0, 77.0, true), Verdict::Held, &filter(), 0.1).is_none());
    }

    #[test]
    fn the_weak_share_is_of_the_latest_accepted_readings() {
        // Ten weak, then ten strong: the weak ones have left the window.
        let mut f = accepted(10, 10);
        for _ in 0..10 {
            f.judge(BeadSide::Left, &reading(10.0, 60.0, false), Verdict::NewNormal, &filter(), 0.1);
        }
        assert!(f.judge(BeadSide::Left, &reading(10.0, 77.0, true), Verdict::Outlier, &filter(), 0.1).is_none());
        assert_eq!(f.weak.len(), FilterParams::default().queue_size);
    }
}

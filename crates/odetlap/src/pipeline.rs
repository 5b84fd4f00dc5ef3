//! The tiling layer: one driver that runs a per-tile encoder over the tiles of a
//! [`Layout`], whatever the method.
//!
//! A method's encoder says what one tile gives ([`TileEncoder::encode`]) and whether a
//! tile sees what its neighbours chose ([`Order`]); [`drive`] runs the tiles in parallel
//! on the rayon pool, phase by phase, reports them as they finish and returns their
//! outputs in tile order, so the file never depends on the number of threads. The
//! paper's loop pins each tile with its earlier neighbours' points (four phases by the
//! parity of the tile's row and column: [`Order::Checkerboard`]); the lattice method's
//! tiles are independent ([`Order::Independent`]). An untiled grid is one tile of its
//! method's encoder, run without the driver.
//!
//! Stages, and the modules that hold them: plan (`layout`, `lattice::tiled::plan`) →
//! encode tiles (this driver with `tiles::PaperTiles` or `lattice::tiled`) → blend
//! (`tiles::solve_tile_rows`, the decoder's) → error-bound layer (`codec::corrections`) →
//! container (`codec`).

use crate::error::Result;
use crate::layout::Layout;
use rayon::prelude::*;

/// Whether a tile's encoding depends on its neighbours'.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Order {
    /// Every tile on its own: all run at once.
    Independent,
    /// Four phases by the parity of the tile's row and column; a tile sees the outputs of
    /// the tiles of earlier phases (never of its own, so a phase runs in any order).
    #[cfg(feature = "research")]
    Checkerboard,
}

/// One tile's encoder, run over a layout by [`drive`].
pub(crate) trait TileEncoder: Sync {
    /// What one tile gives.
    type Out: Send + Sync;
    /// What the driver passes to its progress callback when a tile finishes.
    type Report: Send;

    /// How the tiles depend on each other.
    fn order(&self) -> Order;

    /// Encodes tile `t`. `done[u]` holds tile `u`'s output when `u` ran in an earlier
    /// phase ([`Order::Checkerboard`]; always `None` under [`Order::Independent`]).
    fn encode(&self, t: usize, done: &[Option<Self::Out>]) -> Result<Self::Out>;

    /// The report of a finished tile.
    fn report(&self, out: &Self::Out) -> Self::Report;

    /// How long tile `t` is expected to take, relative to the others (any scale): under
    /// [`Order::Independent`] the costliest start first. Default: all alike.
    fn cost(&self, _t: usize) -> f64 {
        0.0
    }
}

/// The phases of `order` on `layout`: tile indices, each phase in tile order.
pub(crate) fn phases(layout: &Layout, order: Order) -> Vec<Vec<usize>> {
    let n = layout.count();
    match order {
        Order::Independent => vec![(0..n).collect()],
        #[cfg(feature = "research")]
        Order::Checkerboard => {
            let cols = layout.tile_grid().1;
            [(0, 0), (0, 1), (1, 0), (1, 1)]
                .iter()
                .map(|&(a, b)| {
                    (0..n)
                        .filter(|&t| (t / cols) % 2 == a && (t % cols) % 2 == b)
                        .collect()
                })
                .collect()
        }
    }
}

/// Runs `encoder` on every tile of `layout` and returns the outputs in tile order; the
/// first error (in tile order within the first phase that has one) is returned instead.
///
/// Independent tiles run as one parallel map on the pool, and `progress(tiles finished,
/// report)` is called for each in tile order once all have run. Pinned tiles run phase by
/// phase: a phase's tiles are spawned at once and the pool's threads take them as they come
/// free (tiles of the GEBCO DEM cost 0.02 to 5 s of the paper's loop), while this thread
/// calls `progress` as they finish, in the order they finish (which may vary; the outputs
/// do not), and works on tiles between reports.
pub(crate) fn drive<E: TileEncoder>(
    layout: &Layout,
    encoder: &E,
    progress: &mut dyn FnMut(usize, E::Report),
) -> Result<Vec<E::Out>> {
    let n = layout.count();
    if encoder.order() == Order::Independent {
        let none: Vec<Option<E::Out>> = (0..n).map(|_| None).collect();
        // The costliest first, each taken by the next thread free (the longest first
        // is within 4/3 of the best schedule: a tile rough at the bound's scale takes
        // 2-3 times a smooth one), the outputs put back in tile order.
        let costs: Vec<f64> = (0..n).map(|t| encoder.cost(t)).collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]).then(a.cmp(&b)));
        let mut ran: Vec<(usize, Result<E::Out>)> = order
            .into_iter()
            .par_bridge()
            .map(|t| (t, encoder.encode(t, &none)))
            .collect();
        ran.sort_by_key(|r| r.0);
        let outs: Vec<E::Out> = ran.into_iter().map(|r| r.1).collect::<Result<_>>()?;
        for (i, out) in outs.iter().enumerate() {
            progress(i + 1, encoder.report(out));
        }
        return Ok(outs);
    }
    let mut done: Vec<Option<E::Out>> = (0..n).map(|_| None).collect();
    let mut finished = 0;
    for phase in phases(layout, encoder.order()) {
        let mut slots: Vec<Option<Result<E::Out>>> = (0..phase.len()).map(|_| None).collect();
        let (tx, rx) = std::sync::mpsc::channel::<Option<E::Report>>();
        let done_now = &done;
        rayon::in_place_scope(|scope| {
            for (slot, &t) in slots.iter_mut().zip(&phase) {
                let tx = tx.clone();
                scope.spawn(move |_| {
                    let res = encoder.encode(t, done_now);
                    let report = res.as_ref().ok().map(|out| encoder.report(out));
                    *slot = Some(res);
                    let _ = tx.send(report);
                });
            }
            drop(tx);
            let mut left = phase.len();
            while left > 0 {
                match rx.try_recv() {
                    Ok(report) => {
                        left -= 1;
                        finished += 1;
                        if let Some(report) = report {
                            progress(finished, report);
                        }
                    }
                    Err(std::sync::mpsc::TryRecvError::Empty) => {
                        if rayon::yield_now() != Some(rayon::Yield::Executed) {
                            std::thread::sleep(std::time::Duration::from_millis(1));
                        }
                    }
                    Err(std::sync::mpsc::TryRecvError::Disconnected) => break,
                }
            }
        });
        for (&t, res) in phase.iter().zip(slots) {
            done[t] = Some(res.expect("every tile of the phase ran")?);
        }
    }
    Ok(done
        .into_iter()
        .map(|o| o.expect("every tile ran"))
        .collect())
}

#[cfg(all(test, feature = "research"))]
mod tests {
    use super::{drive, phases, Order, TileEncoder};
    use crate::error::{Error, Result};
    use crate::layout::{Layout, Tiling};

    /// Gives each tile the tiles it saw done, and fails on `fail` when set.
    struct Seen {
        order: Order,
        fail: Option<usize>,
    }

    impl TileEncoder for Seen {
        type Out = (usize, Vec<usize>);
        type Report = usize;

        fn order(&self) -> Order {
            self.order
        }

        fn encode(&self, t: usize, done: &[Option<Self::Out>]) -> Result<Self::Out> {
            if self.fail == Some(t) {
                return Err(Error::config(format!("tile {t}")));
            }
            let seen = (0..done.len()).filter(|&u| done[u].is_some()).collect();
            Ok((t, seen))
        }

        fn report(&self, out: &Self::Out) -> usize {
            out.0
        }
    }

    /// A 5 x 3 grid of 16-cell tiles (the last row and column short).
    fn layout() -> Layout {
        Layout::new(
            70,
            40,
            Tiling {
                size: 16,
                margin: 4,
            },
        )
        .unwrap()
    }

    #[test]
    fn checkerboard_tiles_see_exactly_the_earlier_phases() {
        let layout = layout();
        assert_eq!(layout.tile_grid(), (5, 3));
        let ph = phases(&layout, Order::Checkerboard);
        let mut all: Vec<usize> = ph.iter().flatten().copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..15).collect::<Vec<_>>(), "every tile in one phase");
        let phase_of = |t: usize| ph.iter().position(|p| p.contains(&t)).unwrap();
        for pool in [1, 3] {
            let threads = rayon::ThreadPoolBuilder::new()
                .num_threads(pool)
                .build()
                .unwrap();
            let mut reported = Vec::new();
            let enc = Seen {
                order: Order::Checkerboard,
                fail: None,
            };
            let outs = threads
                .install(|| drive(&layout, &enc, &mut |n, t| reported.push((n, t))))
                .unwrap();
            for (t, (id, seen)) in outs.iter().enumerate() {
                assert_eq!(*id, t, "outputs in tile order");
                let want: Vec<usize> = (0..15).filter(|&u| phase_of(u) < phase_of(t)).collect();
                assert_eq!(seen, &want, "tile {t} on {pool} threads");
            }
            let counts: Vec<usize> = reported.iter().map(|r| r.0).collect();
            assert_eq!(counts, (1..=15).collect::<Vec<_>>());
            let mut tiles: Vec<usize> = reported.iter().map(|r| r.1).collect();
            tiles.sort_unstable();
            assert_eq!(
                tiles,
                (0..15).collect::<Vec<_>>(),
                "each tile reported once"
            );
        }
    }

    #[test]
    fn independent_tiles_see_none_and_errors_come_back() {
        let layout = layout();
        let enc = Seen {
            order: Order::Independent,
            fail: None,
        };
        let mut reported = Vec::new();
        let outs = drive(&layout, &enc, &mut |n, t| reported.push((n, t))).unwrap();
        assert!(outs
            .iter()
            .enumerate()
            .all(|(t, o)| o.0 == t && o.1.is_empty()));
        assert_eq!(reported, (0..15).map(|t| (t + 1, t)).collect::<Vec<_>>());
        for order in [Order::Independent, Order::Checkerboard] {
            let enc = Seen {
                order,
                fail: Some(7),
            };
            let err = drive(&layout, &enc, &mut |_, _| {}).unwrap_err();
            assert!(err.to_string().contains("tile 7"), "{err}");
        }
    }
}

//! Effort levels: which of the lattice method's searches a level runs within an error
//! bound. The files of every level meet the bound exactly and decode alike; a level only
//! changes which candidates are tried. Measured on the shared DEMs (`docs/results.md`,
//! *Effort levels*): a plain lattice (no detail layer) was never the smallest file within
//! a bound, a lattice every 27 cells under a detail layer nearly always, and the full
//! fit's refill and Huber rounds buy a detail layer's file nothing.

/// The searches of one effort level within an error bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Breadth {
    /// Plain lattices (no detail layer): spacings ranked by quick fits, the two best
    /// fitted in full.
    pub plain: bool,
    /// Spacings of the lattices under a detail layer, each with a walk over its base
    /// step.
    pub detail_spacings: &'static [usize],
    /// Those lattices fitted in full (refills of the voids and the overhang, Huber
    /// rounds), else by the quick fit.
    pub detail_full_fit: bool,
    /// The detail walk codes every candidate it visits (else it walks on sizes predicted
    /// from the first one coded and codes only the one it settles on).
    pub detail_coded: bool,
    /// Steps of the detail walk either way from its entry.
    pub detail_steps: usize,
    /// The factor between the steps of the walk on predicted sizes.
    pub guided_factor: f64,
    /// The neighbours' prediction on the smallest detail surface.
    pub predicted_on: bool,
    /// ... on the smallest surface of every detail walk (else of the smallest walk only).
    pub predicted_each: bool,
    /// The neighbours' prediction over the coarsest lattice (one node): the smallest
    /// file where a piece is rough at the bound's scale ...
    pub predicted_coarsest: bool,
    /// ... tried only where the best file so far spends at least this many bits a valid
    /// cell (0: always).
    pub coarsest_bits: f64,
}

/// The lowest effort level.
pub(crate) const MIN: u8 = 1;
/// The highest effort level.
pub(crate) const MAX: u8 = 9;
/// The default level: on the shared DEMs within 0.9% of the files of the search before
/// levels (level 6: plain lattices and two detail spacings fitted in full), in a third
/// to a half of its time.
pub(crate) const DEFAULT: u8 = 3;

impl Breadth {
    /// The searches of `level` ([`MIN`] to [`MAX`]; values outside are clamped). Each
    /// level runs what the one below runs and more.
    pub(crate) fn of(level: u8) -> Breadth {
        let mut b = Breadth {
            plain: false,
            detail_spacings: &[27],
            detail_full_fit: false,
            detail_coded: false,
            detail_steps: 8,
            guided_factor: 1.5625,
            predicted_on: false,
            predicted_each: false,
            predicted_coarsest: true,
            coarsest_bits: 1.0,
        };
        let level = level.clamp(MIN, MAX);
        if level >= 2 {
            (b.predicted_on, b.guided_factor, b.coarsest_bits) = (true, 1.25, 0.0);
        }
        if level >= 3 {
            b.detail_coded = true;
        }
        if level >= 4 {
            b.detail_spacings = &[15, 27];
        }
        if level >= 5 {
            b.detail_full_fit = true;
        }
        if level >= 6 {
            b.plain = true;
        }
        if level >= 7 {
            b.predicted_each = true;
        }
        if level >= 8 {
            b.detail_spacings = &[11, 15, 19, 27, 33];
        }
        if level >= 9 {
            b.detail_steps = 12;
        }
        b
    }
}

impl Default for Breadth {
    fn default() -> Self {
        Breadth::of(DEFAULT)
    }
}

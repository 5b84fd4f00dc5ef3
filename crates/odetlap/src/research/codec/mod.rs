//! The research container's payloads: the paper's point schemes (`PNTS`), the paper's
//! tiles of points in grouped streams (`TILE`, `TGRP`) and the fitted method's lattice,
//! points and corrections (`FITD`, `CORR`).

pub(crate) mod fitted;
pub(crate) mod point_tiles;
pub(crate) mod scheme;

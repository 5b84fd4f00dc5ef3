//! Any bytes read as a GeoTIFF: an error or a raster whose grid has its stated cells.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(r) = odetlap_raster::read(data, "fuzz.tif") {
        assert_eq!(r.grid.values().len(), r.grid.rows() * r.grid.cols());
    }
});

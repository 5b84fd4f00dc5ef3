//! Builds `LᵀL` for the grid Laplacian `L` (one row per cell: `deg(c)·z_c − Σ z_n`).

use faer::sparse::SymbolicSparseColMat;

/// The existing 4-neighbours of cell `(r, c)` in a `rows` x `cols` grid, as row-major
/// indices.
pub(crate) fn neighbours(
    rows: usize,
    cols: usize,
    r: usize,
    c: usize,
) -> impl Iterator<Item = usize> {
    let i = r * cols + c;
    [
        (r > 0).then(|| i - cols),
        (c > 0).then(|| i - 1),
        (c + 1 < cols).then(|| i + 1),
        (r + 1 < rows).then(|| i + cols),
    ]
    .into_iter()
    .flatten()
}

/// The lower triangle of `LᵀL` in compressed-column form: its pattern, values and the
/// position of each column's diagonal entry.
///
/// Column `j` of the lower triangle holds the rows `i ≥ j` within Manhattan distance 2 of
/// `j` (the 13-point stencil), each computed as `Σ_k L_ki·L_kj` over the cells `k` that
/// touch both.
pub(crate) fn laplacian_normal_lower(
    rows: usize,
    cols: usize,
) -> (SymbolicSparseColMat<usize>, Vec<f64>, Vec<usize>) {
    let n = rows * cols;
    let deg: Vec<f64> = (0..n)
        .map(|i| neighbours(rows, cols, i / cols, i % cols).count() as f64)
        .collect();
    // L_kj for cells k in the closed neighbourhood of j.
    let l = |k: usize, j: usize| -> f64 {
        if k == j {
            deg[j]
        } else {
            -1.0
        }
    };
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(7 * n);
    let mut values = Vec::with_capacity(7 * n);
    let mut diag = Vec::with_capacity(n);
    col_ptr.push(0);
    let mut entries: Vec<(usize, f64)> = Vec::with_capacity(13);
    for j in 0..n {
        let (rj, cj) = (j / cols, j % cols);
        entries.clear();
        // Cells k with L_kj != 0: j itself and its neighbours.
        let closed_j: Vec<usize> = std::iter::once(j)
            .chain(neighbours(rows, cols, rj, cj))
            .collect();
        for &k in &closed_j {
            let (rk, ck) = (k / cols, k % cols);
            let lkj = l(k, j);
            for i in std::iter::once(k).chain(neighbours(rows, cols, rk, ck)) {
                if i < j {
                    continue;
                }
                let v = lkj * l(k, i);
                match entries.iter_mut().find(|(row, _)| *row == i) {
                    Some(e) => e.1 += v,
                    None => entries.push((i, v)),
                }
            }
        }
        entries.sort_unstable_by_key(|e| e.0);
        for &(i, v) in &entries {
            if i == j {
                diag.push(values.len());
            }
            row_idx.push(i);
            values.push(v);
        }
        col_ptr.push(row_idx.len());
    }
    let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    (pattern, values, diag)
}

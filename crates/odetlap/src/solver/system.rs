//! Builds `LᵀL` for the grid Laplacian `L` (one row per cell: `deg(c)·z_c − Σ z_n`).

use faer::sparse::SymbolicSparseColMat;

#[cfg(test)]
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
/// With `L_cc = deg(c)` and `L_cn = −1` for each existing 4-neighbour `n`, the entries of
/// `LᵀL` in closed form are (a 13-point stencil):
///
/// - diagonal: `deg(j)² + deg(j)`;
/// - 4-neighbours: `−(deg(i) + deg(j))` (adjacent cells share no 4-neighbour);
/// - two cells apart in a row or column: `1` (one common neighbour, the middle cell);
/// - diagonal neighbours: `2` (two common neighbours, the other corners of the square).
///
/// Column `j`'s rows `i ≥ j`, in row-major order, are at offsets (0,0), (0,1), (0,2),
/// (1,−1), (1,0), (1,1) and (2,0) where they exist.
pub(crate) fn laplacian_normal_lower(
    rows: usize,
    cols: usize,
) -> (SymbolicSparseColMat<usize>, Vec<f64>, Vec<usize>) {
    let n = rows * cols;
    let deg = |r: usize, c: usize| -> f64 {
        ((r > 0) as u8 + (c > 0) as u8 + (c + 1 < cols) as u8 + (r + 1 < rows) as u8) as f64
    };
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(7 * n);
    let mut values = Vec::with_capacity(7 * n);
    let mut diag = Vec::with_capacity(n);
    col_ptr.push(0);
    for r in 0..rows {
        for c in 0..cols {
            let j = r * cols + c;
            let dj = deg(r, c);
            diag.push(values.len());
            let mut push = |i: usize, v: f64| {
                row_idx.push(i);
                values.push(v);
            };
            push(j, dj * dj + dj);
            if c + 1 < cols {
                push(j + 1, -(dj + deg(r, c + 1)));
            }
            if c + 2 < cols {
                push(j + 2, 1.0);
            }
            if r + 1 < rows {
                if c > 0 {
                    push(j + cols - 1, 2.0);
                }
                push(j + cols, -(dj + deg(r + 1, c)));
                if c + 1 < cols {
                    push(j + cols + 1, 2.0);
                }
            }
            if r + 2 < rows {
                push(j + 2 * cols, 1.0);
            }
            col_ptr.push(row_idx.len());
        }
    }
    let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    (pattern, values, diag)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `LᵀL` by brute force from the definition of `L`.
    fn brute(rows: usize, cols: usize) -> Vec<Vec<f64>> {
        let n = rows * cols;
        let mut l = vec![vec![0.0; n]; n];
        for r in 0..rows {
            for c in 0..cols {
                let k = r * cols + c;
                let nb: Vec<usize> = neighbours(rows, cols, r, c).collect();
                l[k][k] = nb.len() as f64;
                for j in nb {
                    l[k][j] = -1.0;
                }
            }
        }
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).map(|k| l[k][i] * l[k][j]).sum())
                    .collect()
            })
            .collect()
    }

    #[test]
    fn closed_form_equals_the_product() {
        for (rows, cols) in [(1, 2), (2, 1), (2, 2), (3, 3), (1, 5), (4, 6), (7, 3)] {
            let full = brute(rows, cols);
            let (pattern, values, diag) = laplacian_normal_lower(rows, cols);
            let n = rows * cols;
            let mut lower = vec![vec![0.0; n]; n];
            let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
            for j in 0..n {
                assert_eq!(ri[diag[j]], j);
                for p in cp[j]..cp[j + 1] {
                    lower[ri[p]][j] = values[p];
                }
            }
            for i in 0..n {
                for j in 0..=i {
                    assert_eq!(lower[i][j], full[i][j], "{rows}x{cols} ({i},{j})");
                }
            }
        }
    }
}

//! Row-major pixel grids: the working images every pipeline stage reads and writes.
//!
//! Coordinates are ROI pixels: `x` (= u − roi.x) to the right, `y` (= v − roi.y) down,
//! the centre of pixel `(x, y)` at `(x, y)`.

/// A row-major grid of `width × height` values.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid<T> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width × height` values, row after row.
    pub data: Vec<T>,
}

/// A working gray image: `f32` intensities, nominally 0 to 255.
pub type Plane = Grid<f32>;

/// An 8-bit image: binary masks (0 or 255), edge maps (0 or 255) and 8-bit gray.
pub type Mask = Grid<u8>;

impl<T: Copy + Default> Grid<T> {
    /// A grid filled with `T::default()`.
    pub fn new(width: usize, height: usize) -> Self {
        Grid { width, height, data: vec![T::default(); width * height] }
    }
}

impl<T: Copy> Grid<T> {
    /// Wraps `data`; `None` if its length is not `width × height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Option<Self> {
        (data.len() == width * height).then_some(Grid { width, height, data })
    }

    /// The value at column `x`, row `y`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the grid.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> T {
        self.data[y * self.width + x]
    }

    /// Row `y` as a slice.
    ///
    /// # Panics
    /// If `y >= height`.
    #[inline]
    pub fn row(&self, y: usize) -> &[T] {
        &self.data[y * self.width..(y + 1) * self.width]
    }
}

impl Plane {
    /// Bilinear sample at a sub-pixel position; `None` outside the pixel centres' hull.
    pub fn bilinear(&self, x: f64, y: f64) -> Option<f64> {
        if !(x >= 0.0 && y >= 0.0 && x < self.width as f64 && y < self.height as f64) {
            return None;
        }
        // Non-negative, so truncation is the floor (and no call to `floor`).
        let x0 = x as usize;
        let y0 = y as usize;
        if x0 + 1 >= self.width || y0 + 1 >= self.height {
            // The last row and column are still valid on their exact centres.
            if x0 + 1 == self.width && x == x0 as f64 && y0 < self.height && y == y0 as f64 {
                return Some(self.at(x0, y0) as f64);
            }
            return None;
        }
        let fx = x - x0 as f64;
        let fy = y - y0 as f64;
        let a = self.at(x0, y0) as f64;
        let b = self.at(x0 + 1, y0) as f64;
        let c = self.at(x0, y0 + 1) as f64;
        let d = self.at(x0 + 1, y0 + 1) as f64;
        Some((a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy)
    }
}

/// A point in pixels, `x` right and `y` down (ROI or frame pixels, as the name says).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PointPx {
    /// Horizontal coordinate, px.
    pub x: f64,
    /// Vertical coordinate, px.
    pub y: f64,
}

impl PointPx {
    /// A point at `(x, y)`.
    pub const fn new(x: f64, y: f64) -> Self {
        PointPx { x, y }
    }

    /// Euclidean distance to `other`, px.
    pub fn distance(self, other: PointPx) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

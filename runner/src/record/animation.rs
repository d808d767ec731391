//! The geometry of the animations, in the coordinates of a Rerun 2D view (x to the right, y
//! DOWN), kept apart from the recorder so that it can be checked without a recording.

/// A point of a 2D view [m]: x to the right, y downwards (the view's convention).
pub type Point2 = [f64; 2];

/// Sizes of the cart-pendulum drawing, all proportional to the rod length so that any plant
/// looks the same.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartPendulumGeometry {
    /// Pivot to bob [m].
    pub rod_length: f64,
    /// Half width and half height of the cart [m].
    pub cart_half_size: [f64; 2],
    /// Radius of the bob [m].
    pub bob_radius: f64,
    /// Half thickness of the rod [m].
    pub rod_radius: f64,
}

impl CartPendulumGeometry {
    pub fn new(rod_length: f64) -> Self {
        CartPendulumGeometry {
            rod_length,
            cart_half_size: [0.25 * rod_length, 0.1 * rod_length],
            bob_radius: 0.06 * rod_length,
            rod_radius: 0.012 * rod_length,
        }
    }

    /// The pivot: the centre of the cart, on the rail's axis, at `z` [m].
    pub fn pivot(&self, z: f64) -> Point2 {
        [z, 0.0]
    }

    /// The bob of the pendulum at cart position `z` [m] and angle `beta` [rad], measured
    /// counterclockwise from the downward vertical. In upward-y coordinates the bob sits at
    /// (z + l sin beta, -l cos beta); the view's y axis points down, so y is flipped.
    pub fn bob(&self, z: f64, beta: f64) -> Point2 {
        let l = self.rod_length;
        let (sin, cos) = beta.sin_cos();
        [z + l * sin, l * cos]
    }

    /// The rail: a horizontal line under the cart, from `z_min` to `z_max` [m] plus a margin
    /// that keeps the cart and the swinging bob above it.
    pub fn rail(&self, z_min: f64, z_max: f64) -> [Point2; 2] {
        let margin = self.rod_length + self.cart_half_size[0];
        let y = self.cart_half_size[1];
        [[z_min - margin, y], [z_max + margin, y]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: Point2, b: Point2) -> bool {
        (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12
    }

    #[test]
    fn hanging_bob_is_below_the_cart_in_the_view() {
        let g = CartPendulumGeometry::new(0.5);
        // y grows downwards in the view: below the pivot means larger y.
        assert!(close(g.bob(1.0, 0.0), [1.0, 0.5]));
        assert!(close(g.pivot(1.0), [1.0, 0.0]));
    }

    #[test]
    fn upright_bob_is_above_the_cart_in_the_view() {
        let g = CartPendulumGeometry::new(0.5);
        assert!(close(g.bob(-2.0, PI), [-2.0, -0.5]));
    }

    #[test]
    fn positive_beta_swings_counterclockwise() {
        // A quarter turn counterclockwise from hanging points the rod to the right (+x).
        let g = CartPendulumGeometry::new(2.0);
        assert!(close(g.bob(0.0, PI / 2.0), [2.0, 0.0]));
        // A small positive angle moves the bob to the right and (in the world) up.
        let b = g.bob(0.0, 0.1);
        assert!(b[0] > 0.0 && b[1] < 2.0);
    }

    #[test]
    fn rod_keeps_its_length() {
        let g = CartPendulumGeometry::new(0.7);
        for k in 0..50 {
            let beta = -7.0 + 0.3 * k as f64;
            let (p, b) = (g.pivot(0.3), g.bob(0.3, beta));
            let len = ((b[0] - p[0]).powi(2) + (b[1] - p[1]).powi(2)).sqrt();
            assert!((len - 0.7).abs() < 1e-12);
        }
    }

    #[test]
    fn rail_lies_under_the_cart_and_spans_the_travel() {
        let g = CartPendulumGeometry::new(0.5);
        let [a, b] = g.rail(-1.0, 2.0);
        assert!(
            a[1] > 0.0 && a[1] == b[1],
            "rail is below the pivot in the view"
        );
        assert!(a[0] < -1.5 && b[0] > 2.5, "the bob's reach is on the rail");
    }
}

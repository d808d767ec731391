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

/// The cart-pendulum animation in a `.rrd` recording: its frames buffered at
/// [`ANIMATION_FPS`](crate::record::rrd::ANIMATION_FPS) and sent in columns, the static parts
/// logged once (needs the recorder, hence the feature).
#[cfg(feature = "rerun")]
pub(crate) use recorded::{CartTrack, log_cart_static, send_cart_frames};

#[cfg(feature = "rerun")]
mod recorded {
    use super::CartPendulumGeometry;
    use crate::record::rrd::{ANIMATION_FPS, TIMELINE, entity};
    use rerun::{Boxes2D, Color, EntityPath, LineStrips2D, Points2D, RecordingStream, TimeColumn};

    /// A resolved cart-pendulum animation and its buffered frames.
    pub(crate) struct CartTrack {
        pub(crate) root: EntityPath,
        pub(crate) z: usize,
        pub(crate) beta: usize,
        pub(crate) geometry: CartPendulumGeometry,
        pub(crate) last_frame: Option<f64>,
        /// The latest sample not drawn (drawn at `finish`, so that the final pose is shown).
        pub(crate) pending: Option<(f64, f64, f64)>,
        pub(crate) frames: Vec<(f64, f64, f64)>,
        /// Travel of the cart seen so far, and what the logged rail covers.
        pub(crate) z_range: Option<(f64, f64)>,
        pub(crate) rail_range: Option<(f64, f64)>,
    }

    impl CartTrack {
        pub(crate) fn new(
            root: EntityPath,
            z: usize,
            beta: usize,
            geometry: CartPendulumGeometry,
        ) -> Self {
            CartTrack {
                root,
                z,
                beta,
                geometry,
                last_frame: None,
                pending: None,
                frames: Vec::new(),
                z_range: None,
                rail_range: None,
            }
        }

        /// Takes a sample as a frame when one is due ([`ANIMATION_FPS`]), else keeps it as the pose
        /// to draw at the end. Non-finite poses are never drawn.
        pub(crate) fn observe(&mut self, t: f64, z: f64, beta: f64) {
            let due = self
                .last_frame
                .is_none_or(|last| t >= last + 1.0 / ANIMATION_FPS || t < last);
            if due && z.is_finite() && beta.is_finite() {
                self.push_frame(t, z, beta);
                self.last_frame = Some(t);
                self.pending = None;
            } else {
                self.pending = Some((t, z, beta));
            }
        }

        /// Draws the latest pose not drawn yet (at the end of a run).
        pub(crate) fn draw_pending(&mut self) {
            if let Some((t, z, beta)) = self.pending.take()
                && z.is_finite()
                && beta.is_finite()
            {
                self.push_frame(t, z, beta);
            }
        }

        fn push_frame(&mut self, t: f64, z: f64, beta: f64) {
            self.frames.push((t, z, beta));
            let (lo, hi) = self.z_range.unwrap_or((z, z));
            self.z_range = Some((lo.min(z), hi.max(z)));
        }
    }

    /// The parts of a cart-pendulum drawing that do not move, logged once as static data.
    pub(crate) fn log_cart_static(
        rec: &RecordingStream,
        cart: &CartTrack,
    ) -> rerun::RecordingStreamResult<()> {
        let g = &cart.geometry;
        let half = [g.cart_half_size[0] as f32, g.cart_half_size[1] as f32];
        rec.log_static(
            cart.root.join(&entity(&["cart"])),
            &Boxes2D::update_fields()
                .with_half_sizes([half])
                .with_colors([Color::from_rgb(70, 130, 200)])
                .with_radii([0.01 * g.rod_length as f32]),
        )?;
        rec.log_static(
            cart.root.join(&entity(&["rod"])),
            &LineStrips2D::update_fields()
                .with_colors([Color::from_rgb(220, 220, 220)])
                .with_radii([g.rod_radius as f32]),
        )?;
        rec.log_static(
            cart.root.join(&entity(&["bob"])),
            &Points2D::update_fields()
                .with_colors([Color::from_rgb(230, 90, 60)])
                .with_radii([g.bob_radius as f32]),
        )?;
        Ok(())
    }

    /// Sends the buffered frames of one cart pendulum, and (re)logs the rail when the cart has gone
    /// beyond it.
    pub(crate) fn send_cart_frames(
        rec: &RecordingStream,
        cart: &mut CartTrack,
    ) -> rerun::RecordingStreamResult<()> {
        if let Some((z_min, z_max)) = cart.z_range
            && cart.rail_range.is_none_or(|(a, b)| z_min < a || z_max > b)
        {
            let [a, b] = cart.geometry.rail(z_min, z_max);
            rec.log_static(
                cart.root.join(&entity(&["rail"])),
                &LineStrips2D::new([[[a[0] as f32, a[1] as f32], [b[0] as f32, b[1] as f32]]])
                    .with_colors([Color::from_rgb(150, 150, 150)])
                    .with_radii([0.008 * cart.geometry.rod_length as f32]),
            )?;
            cart.rail_range = Some((z_min, z_max));
        }
        if cart.frames.is_empty() {
            return Ok(());
        }
        let g = cart.geometry;
        let time = TimeColumn::new_duration_secs(TIMELINE, cart.frames.iter().map(|f| f.0));
        let f32_point = |p: [f64; 2]| [p[0] as f32, p[1] as f32];
        let centers: Vec<[f32; 2]> = cart
            .frames
            .iter()
            .map(|&(_, z, _)| f32_point(g.pivot(z)))
            .collect();
        let bobs: Vec<[f32; 2]> = cart
            .frames
            .iter()
            .map(|&(_, z, beta)| f32_point(g.bob(z, beta)))
            .collect();
        let rods: Vec<[[f32; 2]; 2]> = centers.iter().zip(&bobs).map(|(c, b)| [*c, *b]).collect();
        rec.send_columns(
            cart.root.join(&entity(&["cart"])),
            [time.clone()],
            Boxes2D::update_fields()
                .with_centers(centers)
                .columns_of_unit_batches()?,
        )?;
        rec.send_columns(
            cart.root.join(&entity(&["rod"])),
            [time.clone()],
            LineStrips2D::update_fields()
                .with_strips(rods)
                .columns_of_unit_batches()?,
        )?;
        rec.send_columns(
            cart.root.join(&entity(&["bob"])),
            [time],
            Points2D::update_fields()
                .with_positions(bobs)
                .columns_of_unit_batches()?,
        )?;
        cart.frames.clear();
        Ok(())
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

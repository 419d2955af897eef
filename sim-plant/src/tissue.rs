//! Needle-tissue forces for a stiff straight needle in a gel block with a stiffer block inside it.
//!
//! Per block, in the order a needle meets them (Okamura et al. 2004; Jackson & Çavuşoğlu 2012):
//!
//! - **Stiffness** before puncture: the tip indents the face the needle came through by `x`; the
//!   surface pushes back along that face's normal with `a1 x + a2 x²`. When that force reaches the puncture force the
//!   block is punctured, the surface relaxes, and the needle's line at that moment becomes the
//!   block's *track*.
//! - **Cutting** while the tip advances into uncut material of the block: `C·tanh(v/ε)` against
//!   the axial speed `v` (re-insertion along the track cuts nothing).
//! - **Friction** along the inserted length `l`: `−l (c_f tanh(v/ε) + b_f v)` along the axis, for
//!   insertion and extraction alike.
//! - **Lateral stiffness**: each point of the inserted shaft is pulled back to the track by
//!   `−k_lat δ(σ)` per unit length; for a straight needle `δ` is linear in the distance `σ` from
//!   the tip, so force and moment have closed forms (no quadrature).
//!
//! The outer block's friction and lateral terms act on the shaft outside the inner block once the
//! inner block is punctured. Forces are in N, moments about the tip in N·mm, lengths in mm.

use nalgebra::{Matrix3, Vector3};
use sabir_config::{TissueBlock, TissueParams};

use crate::kinematics::NeedleState;

/// Index of the outer (gel) block.
pub const OUTER: usize = 0;
/// Index of the inner (stiffer) block.
pub const INNER: usize = 1;

/// Where a punctured block's channel runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// Where the needle entered the block's surface.
    pub entry: Vector3<f64>,
    /// The needle axis at puncture.
    pub direction: Vector3<f64>,
    /// Deepest tip position cut so far, measured along `direction` from `entry`.
    pub max_depth: f64,
}

/// The state of one block.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BlockState {
    /// The channel cut by the last puncture, if any.
    pub track: Option<Track>,
    /// Whether the needle is in that channel now.
    pub engaged: bool,
}

/// The tissue's action on the needle at one instant, and what produced it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TissueWrench {
    /// Total force on the needle, N.
    pub force: Vector3<f64>,
    /// Total moment about the tip, N·mm.
    pub moment: Vector3<f64>,
    /// Pre-puncture surface force magnitude per block, N.
    pub contact: [f64; 2],
    /// Needle length inside each block, mm.
    pub inserted: [f64; 2],
    /// Cutting force magnitude per block, N.
    pub cutting: [f64; 2],
    /// Axial friction force magnitude per block, N.
    pub friction: [f64; 2],
    /// Lateral force magnitude per block, N.
    pub lateral: [f64; 2],
    /// How fast the axial resistance grows with the axial speed, `−∂F_axial/∂v` ≥ 0, N·s/mm: the
    /// plant integrates this part implicitly (smoothed Coulomb friction and cutting are very steep
    /// near zero speed).
    pub axial_damping: f64,
}

/// The two blocks and their state.
#[derive(Debug, Clone, PartialEq)]
pub struct Tissue {
    params: TissueParams,
    blocks: [BlockState; 2],
    punctures: [u32; 2],
}

fn inside(b: &TissueBlock, p: &Vector3<f64>) -> bool {
    (0..3).all(|a| p[a] >= b.min[a] && p[a] <= b.max[a])
}

/// Interval of distances back from the tip, `[σa, σb]`, over which the segment hub→tip lies in
/// the box; `None` if it misses.
fn clip(b: &TissueBlock, needle: &NeedleState, length: f64) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let span = needle.tip - needle.hub;
    for a in 0..3 {
        if span[a].abs() < 1e-12 {
            if needle.hub[a] < b.min[a] || needle.hub[a] > b.max[a] {
                return None;
            }
        } else {
            let ta = (b.min[a] - needle.hub[a]) / span[a];
            let tb = (b.max[a] - needle.hub[a]) / span[a];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    (t1 > t0).then_some(((1.0 - t1) * length, (1.0 - t0) * length))
}

/// The face through which the needle (hub → tip) enters the box, and the tip's indentation below
/// it along its outward normal: the surface the needle is pushing on.
fn entry_face(b: &TissueBlock, needle: &NeedleState) -> (f64, Vector3<f64>) {
    let span = needle.tip - needle.hub;
    let mut best = (f64::NEG_INFINITY, 0usize, 0.0f64);
    for a in 0..3 {
        if span[a].abs() < 1e-12 {
            continue;
        }
        // The slab plane the ray crosses last on its way in is the entry face.
        let (plane, sign) = if span[a] > 0.0 {
            (b.min[a], -1.0)
        } else {
            (b.max[a], 1.0)
        };
        let t = (plane - needle.hub[a]) / span[a];
        if t > best.0 {
            best = (t, a, sign);
        }
    }
    let (_, a, sign) = best;
    let mut n = Vector3::zeros();
    n[a] = sign;
    let plane = if sign < 0.0 { b.min[a] } else { b.max[a] };
    ((needle.tip[a] - plane) * -sign, n)
}

/// Moments `∫σ⁰, ∫σ¹, ∫σ²` over an interval.
fn moments((a, b): (f64, f64)) -> [f64; 3] {
    [b - a, (b * b - a * a) / 2.0, (b * b * b - a * a * a) / 3.0]
}

impl Tissue {
    /// Untouched tissue.
    pub fn new(params: &TissueParams) -> Self {
        Self {
            params: params.clone(),
            blocks: [BlockState::default(); 2],
            punctures: [0; 2],
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &TissueParams {
        &self.params
    }

    /// State of each block.
    pub fn blocks(&self) -> &[BlockState; 2] {
        &self.blocks
    }

    /// How many times each block has been punctured.
    pub fn punctures(&self) -> [u32; 2] {
        self.punctures
    }

    fn block(&self, k: usize) -> &TissueBlock {
        if k == OUTER {
            &self.params.outer
        } else {
            &self.params.inner
        }
    }

    /// Whether the tissue can act on the needle now or within `margin` mm of tip travel: the
    /// plant sub-steps only then.
    pub fn may_touch(&self, needle: &NeedleState, margin: f64) -> bool {
        if self.blocks.iter().any(|b| b.engaged) {
            return true;
        }
        let o = &self.params.outer;
        (0..3).all(|a| needle.tip[a] >= o.min[a] - margin && needle.tip[a] <= o.max[a] + margin)
    }

    /// The wrench on the needle at this instant, advancing the tissue's state (punctures, cut
    /// depth, engagement). `tip_velocity` in mm/s; `length` is the hub-to-tip needle length.
    pub fn wrench(
        &mut self,
        needle: &NeedleState,
        tip_velocity: &Vector3<f64>,
        length: f64,
    ) -> TissueWrench {
        let eps = self.params.velocity_epsilon;
        let d = needle.axis;
        let v_axial = tip_velocity.dot(&d);
        let mut w = TissueWrench::default();
        let mut intervals = [None; 2];
        for k in [INNER, OUTER] {
            let block = self.block(k).clone();
            let interval = clip(&block, needle, length);
            intervals[k] = interval;
            let tip_inside = inside(&block, &needle.tip);
            let state = self.blocks[k];
            if state.engaged && interval.is_none() {
                // The needle has left the block; its channel stays for a later re-entry.
                self.blocks[k].engaged = false;
            }
            if !self.blocks[k].engaged && tip_inside {
                let rejoins = state.track.is_some_and(|t| {
                    let rel = needle.tip - t.entry;
                    let off = rel - t.direction * rel.dot(&t.direction);
                    off.norm() <= self.params.hole_tolerance
                        && d.dot(&t.direction) > (1.0f64).to_radians().cos()
                });
                if rejoins {
                    self.blocks[k].engaged = true;
                } else {
                    let (x, n) = entry_face(&block, needle);
                    let f = block.stiffness * x + block.stiffness_quadratic * x * x;
                    if f >= block.puncture_force {
                        let entry = needle.tip + n * x;
                        self.blocks[k] = BlockState {
                            track: Some(Track {
                                entry,
                                direction: d,
                                max_depth: (needle.tip - entry).dot(&d),
                            }),
                            engaged: true,
                        };
                        self.punctures[k] += 1;
                    } else {
                        w.contact[k] = f;
                        w.force += n * f;
                    }
                }
            }
        }
        // Forces of the engaged blocks, on the shaft inside each (outer minus engaged inner).
        for k in [INNER, OUTER] {
            let state = self.blocks[k];
            let (Some(track), true, Some(interval)) = (state.track, state.engaged, intervals[k])
            else {
                continue;
            };
            let block = self.block(k).clone();
            let mut m = moments(interval);
            if k == OUTER
                && self.blocks[INNER].engaged
                && let Some(inner) = intervals[INNER]
            {
                let mi = moments(inner);
                for i in 0..3 {
                    m[i] -= mi[i];
                }
            }
            let length_in = m[0].max(0.0);
            w.inserted[k] = length_in;
            // Axial friction.
            let fric = length_in
                * (block.friction * (v_axial / eps).tanh() + block.viscous_friction * v_axial);
            w.friction[k] = fric.abs();
            w.force -= d * fric;
            let sech2 = 1.0 - (v_axial / eps).tanh().powi(2);
            w.axial_damping += length_in * (block.friction * sech2 / eps + block.viscous_friction);
            // Cutting at the tip while it advances into new material of this block.
            // (While the tip is in the inner block, the outer block's channel still deepens, but
            // the cutting force is the inner block's.)
            let tip_in_inner = k == OUTER && inside(&self.params.inner, &needle.tip);
            if inside(&block, &needle.tip) {
                let depth = (needle.tip - track.entry).dot(&track.direction);
                if depth >= track.max_depth {
                    if !tip_in_inner {
                        let cut = block.cutting_force * (v_axial.max(0.0) / eps).tanh();
                        w.cutting[k] = cut;
                        w.force -= d * cut;
                        if v_axial > 0.0 {
                            let sech2 = 1.0 - (v_axial / eps).tanh().powi(2);
                            w.axial_damping += block.cutting_force * sech2 / eps;
                        }
                    }
                    if let Some(t) = self.blocks[k].track.as_mut() {
                        t.max_depth = depth;
                    }
                }
            }
            // Lateral stiffness towards the track.
            let u = track.direction;
            let project = Matrix3::identity() - u * u.transpose();
            let delta0 = project * (needle.tip - track.entry);
            let delta1 = project * d;
            let f_lat = -(delta0 * m[0] - delta1 * m[1]) * block.lateral_stiffness;
            let m_lat = d.cross(&(delta0 * m[1] - delta1 * m[2])) * block.lateral_stiffness;
            w.lateral[k] = f_lat.norm();
            w.force += f_lat;
            w.moment += m_lat;
        }
        w
    }
}

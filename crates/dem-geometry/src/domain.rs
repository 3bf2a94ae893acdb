//! The outer shapes a continuum can fill: sphere, box, cylinder.
//!
//! Every domain is centred on the origin; the cylinder's axis is `z`.

use nalgebra::Vector3;

use crate::GeometryError;

/// The region the packing fills (model.md section 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Domain {
    /// A ball of the given diameter.
    Sphere {
        /// m.
        diameter: f64,
    },
    /// A rectangular box of the given edge lengths along x, y, z.
    Box {
        /// Edge lengths along x, y, z (m).
        lengths: [f64; 3],
    },
    /// A circular cylinder of the given diameter with its axis along z.
    Cylinder {
        /// m.
        diameter: f64,
        /// Along z (m).
        height: f64,
    },
}

/// Domain sizes accepted (m). Outside, the cubes and fifth powers of element
/// radii that masses, inertias and volumes take leave the normal range of `f64`
/// (a 1e-110 m sphere has a volume of 0), so no arithmetic downstream can be
/// trusted; inside, every such power of any element radius is a normal number.
pub const LENGTH_RANGE: (f64, f64) = (1e-12, 1e12);

impl Domain {
    /// Name as used in configuration files.
    pub fn kind(&self) -> &'static str {
        match self {
            Domain::Sphere { .. } => "sphere",
            Domain::Box { .. } => "box",
            Domain::Cylinder { .. } => "cylinder",
        }
    }

    /// Rejects sizes outside [`LENGTH_RANGE`], naming the offending key.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let (lo, hi) = LENGTH_RANGE;
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(GeometryError::invalid(
                    key,
                    v,
                    format!("a length in [{lo:e}, {hi:e}] (m)"),
                ))
            }
        };
        match *self {
            Domain::Sphere { diameter } => positive("diameter", diameter),
            Domain::Box { lengths } => {
                positive("lengths[0]", lengths[0])?;
                positive("lengths[1]", lengths[1])?;
                positive("lengths[2]", lengths[2])
            }
            Domain::Cylinder { diameter, height } => {
                positive("diameter", diameter)?;
                positive("height", height)
            }
        }
    }

    /// Volume of the domain (m^3).
    pub fn volume(&self) -> f64 {
        match *self {
            Domain::Sphere { diameter } => std::f64::consts::PI * diameter.powi(3) / 6.0,
            Domain::Box { lengths } => lengths[0] * lengths[1] * lengths[2],
            Domain::Cylinder { diameter, height } => {
                std::f64::consts::PI * diameter * diameter / 4.0 * height
            }
        }
    }

    /// Half extents of the axis-aligned bounding box.
    pub fn half_extents(&self) -> Vector3<f64> {
        match *self {
            Domain::Sphere { diameter } => Vector3::repeat(diameter / 2.0),
            Domain::Box { lengths } => Vector3::new(lengths[0], lengths[1], lengths[2]) / 2.0,
            Domain::Cylinder { diameter, height } => {
                Vector3::new(diameter / 2.0, diameter / 2.0, height / 2.0)
            }
        }
    }

    /// The smallest extent of the domain (diameter, shortest edge, ...).
    pub fn min_extent(&self) -> f64 {
        2.0 * self.half_extents().min()
    }

    /// Distance from an interior point to the domain surface (negative outside).
    pub fn depth(&self, p: &Vector3<f64>) -> f64 {
        self.nearest_wall(p).0
    }

    /// Depth of `p` below the surface and the outward normal of the nearest wall.
    ///
    /// For a box and a cylinder the nearest face wins; at the centre of a sphere
    /// the normal is arbitrary (+z), which only matters when the ball is tiny.
    pub fn nearest_wall(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        match *self {
            Domain::Sphere { diameter } => {
                let r = p.norm();
                let n = if r > 0.0 { p / r } else { Vector3::z() };
                (diameter / 2.0 - r, n)
            }
            Domain::Box { lengths } => {
                let mut best = (f64::INFINITY, Vector3::zeros());
                for a in 0..3 {
                    let h = lengths[a] / 2.0;
                    let d_plus = h - p[a];
                    let d_minus = h + p[a];
                    if d_plus < best.0 {
                        let mut n = Vector3::zeros();
                        n[a] = 1.0;
                        best = (d_plus, n);
                    }
                    if d_minus < best.0 {
                        let mut n = Vector3::zeros();
                        n[a] = -1.0;
                        best = (d_minus, n);
                    }
                }
                best
            }
            Domain::Cylinder { diameter, height } => {
                let rho = (p.x * p.x + p.y * p.y).sqrt();
                let d_side = diameter / 2.0 - rho;
                let d_top = height / 2.0 - p.z;
                let d_bottom = height / 2.0 + p.z;
                if d_side <= d_top && d_side <= d_bottom {
                    let n = if rho > 0.0 {
                        Vector3::new(p.x / rho, p.y / rho, 0.0)
                    } else {
                        Vector3::x()
                    };
                    (d_side, n)
                } else if d_top <= d_bottom {
                    (d_top, Vector3::z())
                } else {
                    (d_bottom, -Vector3::z())
                }
            }
        }
    }

    /// Calls `f(penetration, outward_normal)` for every wall that a sphere of radius
    /// `r` at `p` penetrates. Unlike [`Domain::nearest_wall`] this sees two faces at
    /// once near an edge, which the packer needs to keep spheres out of corners.
    #[inline]
    pub fn for_each_wall_contact(
        &self,
        p: &Vector3<f64>,
        r: f64,
        mut f: impl FnMut(f64, Vector3<f64>),
    ) {
        match *self {
            Domain::Sphere { diameter } => {
                let rho = p.norm();
                let d = diameter / 2.0 - rho;
                if d < r {
                    let n = if rho > 0.0 { p / rho } else { Vector3::z() };
                    f(r - d, n);
                }
            }
            Domain::Box { lengths } => {
                for a in 0..3 {
                    let h = lengths[a] / 2.0;
                    let mut n = Vector3::zeros();
                    if h - p[a] < r {
                        n[a] = 1.0;
                        f(r - (h - p[a]), n);
                    } else if h + p[a] < r {
                        n[a] = -1.0;
                        f(r - (h + p[a]), n);
                    }
                }
            }
            Domain::Cylinder { diameter, height } => {
                let rho = (p.x * p.x + p.y * p.y).sqrt();
                if diameter / 2.0 - rho < r {
                    let n = if rho > 0.0 {
                        Vector3::new(p.x / rho, p.y / rho, 0.0)
                    } else {
                        Vector3::x()
                    };
                    f(r - (diameter / 2.0 - rho), n);
                }
                if height / 2.0 - p.z < r {
                    f(r - (height / 2.0 - p.z), Vector3::z());
                } else if height / 2.0 + p.z < r {
                    f(r - (height / 2.0 + p.z), -Vector3::z());
                }
            }
        }
    }

    /// Hard-wall constraint: moves a sphere of radius `r` at `p` back inside and
    /// removes the outward part of its velocity `v` at every wall it reached.
    #[inline]
    pub fn constrain(&self, p: &mut Vector3<f64>, v: &mut Vector3<f64>, r: f64) {
        let radial = |p: &mut Vector3<f64>, v: &mut Vector3<f64>, lim: f64, axes: usize| {
            let rho = (0..axes).map(|a| p[a] * p[a]).sum::<f64>().sqrt();
            if rho > lim {
                let n: Vector3<f64> =
                    Vector3::from_fn(|a, _| if a < axes { p[a] / rho } else { 0.0 });
                for a in 0..axes {
                    p[a] *= lim / rho;
                }
                let vn = v.dot(&n);
                if vn > 0.0 {
                    *v -= vn * n;
                }
            }
        };
        let axial = |p: &mut Vector3<f64>, v: &mut Vector3<f64>, a: usize, lim: f64| {
            if p[a] > lim {
                p[a] = lim;
                v[a] = v[a].min(0.0);
            } else if p[a] < -lim {
                p[a] = -lim;
                v[a] = v[a].max(0.0);
            }
        };
        match *self {
            Domain::Sphere { diameter } => radial(p, v, diameter / 2.0 - r, 3),
            Domain::Box { lengths } => {
                for (a, l) in lengths.iter().enumerate() {
                    axial(p, v, a, l / 2.0 - r);
                }
            }
            Domain::Cylinder { diameter, height } => {
                radial(p, v, diameter / 2.0 - r, 2);
                axial(p, v, 2, height / 2.0 - r);
            }
        }
    }

    /// The hard walls' reaction: removes from `f` its outward part at every wall that
    /// a sphere of radius `r` at `p` touches (within `slack`), as a wall would.
    #[inline]
    pub fn wall_reaction(&self, p: &Vector3<f64>, r: f64, slack: f64, f: &mut Vector3<f64>) {
        self.for_each_wall_contact(p, r + slack, |_, n| {
            let fn_ = f.dot(&n);
            if fn_ > 0.0 {
                *f -= fn_ * n;
            }
        });
    }

    /// Moves `p` the least distance so that a sphere of radius `r` is inside.
    /// Requires `r` smaller than half the minimum extent.
    pub fn project_inside(&self, p: &Vector3<f64>, r: f64) -> Vector3<f64> {
        match *self {
            Domain::Sphere { diameter } => {
                let lim = diameter / 2.0 - r;
                let n = p.norm();
                if n > lim { p * (lim / n) } else { *p }
            }
            Domain::Box { lengths } => {
                let mut q = *p;
                for a in 0..3 {
                    let lim = lengths[a] / 2.0 - r;
                    q[a] = q[a].clamp(-lim, lim);
                }
                q
            }
            Domain::Cylinder { diameter, height } => {
                let mut q = *p;
                let lim = diameter / 2.0 - r;
                let rho = (q.x * q.x + q.y * q.y).sqrt();
                if rho > lim {
                    q.x *= lim / rho;
                    q.y *= lim / rho;
                }
                let zl = height / 2.0 - r;
                q.z = q.z.clamp(-zl, zl);
                q
            }
        }
    }

    /// The same shape shrunk by `margin` on every side (used to sample centres).
    pub fn shrunk(&self, margin: f64) -> Domain {
        match *self {
            Domain::Sphere { diameter } => Domain::Sphere {
                diameter: diameter - 2.0 * margin,
            },
            Domain::Box { lengths } => Domain::Box {
                lengths: lengths.map(|l| l - 2.0 * margin),
            },
            Domain::Cylinder { diameter, height } => Domain::Cylinder {
                diameter: diameter - 2.0 * margin,
                height: height - 2.0 * margin,
            },
        }
    }

    /// Scales every length of the domain by `s`.
    pub fn scaled(&self, s: f64) -> Domain {
        match *self {
            Domain::Sphere { diameter } => Domain::Sphere {
                diameter: diameter * s,
            },
            Domain::Box { lengths } => Domain::Box {
                lengths: lengths.map(|l| l * s),
            },
            Domain::Cylinder { diameter, height } => Domain::Cylinder {
                diameter: diameter * s,
                height: height * s,
            },
        }
    }

    /// Whether `p` is inside (or on) the domain.
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        self.depth(p) >= 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn volumes_match_formulas() {
        let s = Domain::Sphere { diameter: 2.0 };
        assert!((s.volume() - 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-14);
        let b = Domain::Box {
            lengths: [1.0, 2.0, 3.0],
        };
        assert_eq!(b.volume(), 6.0);
        let c = Domain::Cylinder {
            diameter: 2.0,
            height: 3.0,
        };
        assert!((c.volume() - 3.0 * std::f64::consts::PI).abs() < 1e-14);
    }

    #[test]
    fn projection_puts_sphere_inside() {
        for d in [
            Domain::Sphere { diameter: 2.0 },
            Domain::Box {
                lengths: [1.0, 2.0, 3.0],
            },
            Domain::Cylinder {
                diameter: 2.0,
                height: 3.0,
            },
        ] {
            let p = Vector3::new(5.0, -7.0, 3.0);
            let q = d.project_inside(&p, 0.1);
            assert!(d.depth(&q) >= 0.1 - 1e-12, "{d:?}");
        }
    }
}

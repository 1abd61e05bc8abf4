//! Standard Denavit–Hartenberg tables: `T(i−1, i) = Rz(θ)·Tz(d)·Tx(a)·Rx(α)` with
//! `θ = sign·q + θ_offset` (`docs/robots.md`, e.g. KUKA's `θ1 = −A1`).

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{ChainElement, SerialChain};

/// One row of a DH table (a `[[robot.dh]]` entry). Lengths in mm, angles in degrees. A
/// calibrated table is written the same way, with the arm's measured values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhRow {
    /// Link length `a`, mm.
    pub a_mm: f64,
    /// Link twist `α`, degrees.
    pub alpha_deg: f64,
    /// Link offset `d`, mm.
    pub d_mm: f64,
    /// Joint angle offset, degrees: `θ = sign·q + θ_offset`.
    #[serde(default)]
    pub theta_offset_deg: f64,
    /// `+1` or `−1`: the controller's joint direction against the DH `z` axis.
    #[serde(default = "one")]
    pub theta_sign: f64,
}

fn one() -> f64 {
    1.0
}

/// The chain of a DH table, joints named `a1`, `a2`, …
pub fn chain_from_table(name: &str, rows: &[DhRow]) -> SerialChain {
    let mut elements = Vec::with_capacity(3 * rows.len());
    for (i, r) in rows.iter().enumerate() {
        elements.push(ChainElement::Fixed(Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), r.theta_offset_deg.to_radians()),
        )));
        let sign = if r.theta_sign < 0.0 { -1.0 } else { 1.0 };
        elements.push(ChainElement::Revolute {
            name: format!("a{}", i + 1),
            axis: Unit::new_normalize(Vector3::new(0.0, 0.0, sign)),
        });
        elements.push(ChainElement::Fixed(
            Isometry3::from_parts(Translation3::new(r.a_mm, 0.0, r.d_mm), UnitQuaternion::identity())
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r.alpha_deg.to_radians()),
        ));
    }
    SerialChain::new(name, elements)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    /// The textbook matrix of one DH row.
    fn dh_matrix(a: f64, alpha: f64, d: f64, theta: f64) -> Matrix4<f64> {
        let (st, ct) = theta.sin_cos();
        let (sa, ca) = alpha.sin_cos();
        Matrix4::new(ct, -st * ca, st * sa, a * ct, st, ct * ca, -ct * sa, a * st, 0.0, sa, ca, d, 0.0, 0.0, 0.0, 1.0)
    }

    #[test]
    fn chain_equals_the_product_of_textbook_matrices() {
        let rows = [
            DhRow { a_mm: 150.0, alpha_deg: -90.0, d_mm: 505.0, theta_offset_deg: 0.0, theta_sign: -1.0 },
            DhRow { a_mm: 760.0, alpha_deg: 180.0, d_mm: 0.0, theta_offset_deg: -90.0, theta_sign: 1.0 },
            DhRow { a_mm: 140.0, alpha_deg: 33.0, d_mm: 12.0, theta_offset_deg: 17.0, theta_sign: 1.0 },
        ];
        let chain = chain_from_table("t", &rows);
        let q = [0.3, -1.1, 2.0];
        let mut m = Matrix4::identity();
        for (r, &qi) in rows.iter().zip(&q) {
            let theta = r.theta_sign * qi + r.theta_offset_deg.to_radians();
            m *= dh_matrix(r.a_mm, r.alpha_deg.to_radians(), r.d_mm, theta);
        }
        let t = chain.pose(&q).unwrap().to_homogeneous();
        assert!((t - m).abs().max() < 1e-9, "{t} vs {m}");
    }
}

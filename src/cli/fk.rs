//! `beadscope fk`.

use beadscope::kinematics::robot::{RobotChoice, RobotParams};

use super::FkArgs;

/// Prints `{"matrix_mm": [[…]], "manipulability": w}` for the given joints.
pub fn run(args: &FkArgs) -> anyhow::Result<()> {
    let mut params = RobotParams::from(args.robot.parse::<RobotChoice>()?);
    if params.urdf.is_some() {
        params.base_link = Some(args.base_link.clone());
        params.tip_link = Some(args.tip_link.clone());
    }
    let chain = params.chain(std::path::Path::new("."))?;
    anyhow::ensure!(
        args.joints_deg.len() == chain.dof(),
        "--joints-deg has {} angles; robot `{}` has {} joints",
        args.joints_deg.len(),
        chain.name,
        chain.dof()
    );
    let q: Vec<f64> = args.joints_deg.iter().map(|d| d.to_radians()).collect();
    let t = chain.pose(&q)?.to_homogeneous();
    let w = chain.manipulability(&q)?;
    let matrix: Vec<Vec<f64>> = (0..4).map(|r| (0..4).map(|c| t[(r, c)]).collect()).collect();
    #[derive(serde::Serialize)]
    struct Fk {
        matrix_mm: Vec<Vec<f64>>,
        manipulability: f64,
    }
    println!("{}", serde_json::to_string(&Fk { matrix_mm: matrix, manipulability: w })?);
    Ok(())
}

//! Table 2.1 of the dissertation against the default preset (tolerances stated per row).
#![allow(clippy::needless_range_loop)]

use reconf_origami::central::{CentralTendonSolver, SvjStates, SweepEnd, THESIS_STEP, final_shapes};
use reconf_origami::{Chirality, ModuleGeometry, ModuleGeometrySpec, TopFrame};

use reconf_units::M_PER_MM;

/// `(euler_xyz rad, d mm)` of a published row.
struct Row {
    euler: [f64; 3],
    d_mm: [f64; 3],
}

fn check(name: &str, soft: [bool; 3], row: &Row, expect_end: SweepEnd, tol_rad: f64, tol_mm: f64) {
    let g = ModuleGeometry::table21(Chirality::Ccw);
    let mut solver = CentralTendonSolver::try_new(vec![g], vec![SvjStates(soft)], 1.0).expect("solver");
    let traj = solver.sweep(THESIS_STEP, None).expect("sweep");
    assert_eq!(traj.end, expect_end, "{name}");
    let last = traj.last().expect("points");
    let m = &last.modules[0];
    for k in 0..3 {
        assert!(
            (m.euler_xyz[k] - row.euler[k]).abs() <= tol_rad,
            "{name} angle {k}: {:?} vs {:?}",
            m.euler_xyz,
            row.euler
        );
        assert!((m.d[k] / M_PER_MM - row.d_mm[k]).abs() <= tol_mm, "{name} d {k}: {:?} vs {:?}", m.d, row.d_mm);
    }
    assert!(last.convergence.kkt_residual < 1e-7);
}

#[test]
fn preset_link_lengths_follow_from_the_scoped_geometry() {
    let g = ModuleGeometry::table21(Chirality::Ccw);
    for i in 0..3 {
        assert!((g.vertical_lengths()[i] / M_PER_MM - 38.687).abs() < 1e-3);
        assert!((g.diagonal_rest_lengths()[i] / M_PER_MM - 52.752).abs() < 1e-3);
    }
    let twist = g.rest_pose().euler_xyz()[2];
    assert!((twist.to_degrees() - 9.91).abs() < 0.005, "{}", twist.to_degrees());
    // The literal dimensions: 38.5 mm verticals and 48.5 mm diagonals, 45 mm plates.
    let lit = ModuleGeometry::literal(Chirality::Ccw);
    for i in 0..3 {
        assert!((lit.vertical_lengths()[i] / M_PER_MM - 38.5).abs() < 1e-9);
        assert!((lit.diagonal_rest_lengths()[i] / M_PER_MM - 48.5).abs() < 1e-9);
        assert!((lit.top_sides()[i] / M_PER_MM - 45.0).abs() < 1e-9);
    }
}

#[test]
fn t_m1_slant_one_soft() {
    // SVJ 3 soft; the branch ends where the soft diagonal's ends meet (vertex contact).
    let row = Row { euler: [-1.01, 0.12, 0.83], d_mm: [-26.26, 12.16, 15.01] };
    check("T_m1", [false, false, true], &row, SweepEnd::BranchLost, 0.01, 0.1);
}

#[test]
fn t_m2_bend_two_soft() {
    // SVJs 1 and 3 soft; the symmetric branch loses stability near 19.7 mm of pull.
    let row = Row { euler: [-3.05, -1.37, -0.98], d_mm: [-14.34, -0.82, 11.97] };
    check("T_m2", [true, false, true], &row, SweepEnd::BranchLost, 0.07, 0.2);
}

#[test]
fn t_m3_collapse_three_soft() {
    // The minimum-energy collapse stays parallel (alpha = beta = 0, d on the axis) and
    // loses stability at d_z ~ 4.4 mm with phi ~ 2.125; the thesis prints phi = 2.06 at
    // d_z = 0. Tolerance: 0.07 rad on phi, d_z documented, not matched.
    let g = ModuleGeometry::table21(Chirality::Ccw);
    let mut solver = CentralTendonSolver::try_new(vec![g.clone()], vec![SvjStates([true; 3])], 1.0).expect("solver");
    let traj = solver.sweep(THESIS_STEP, None).expect("sweep");
    assert_eq!(traj.end, SweepEnd::BranchLost);
    let m = &traj.last().expect("points").modules[0];
    assert!(m.euler_xyz[0].abs() < 1e-6 && m.euler_xyz[1].abs() < 1e-6);
    assert!(m.d[0].abs() < 1e-8 && m.d[1].abs() < 1e-8);
    assert!((m.euler_xyz[2] - 2.06).abs() < 0.07, "{:?}", m.euler_xyz);
    assert!(m.d[2] / M_PER_MM > 3.0 && m.d[2] / M_PER_MM < 6.0, "{:?}", m.d);
    // The kinematic C3 branch continued towards plate contact: at b = 1.2 mm the joint
    // planes are 0.14 mm apart and phi is within 0.002 of the contact value
    // 2 asin(a / 2r) = 2.149 (the kinematics closes just before d_z = 0).
    let mut shape = g.rest_shape();
    let rest = g.diagonal_rest_lengths()[0];
    for k in 1..=200 {
        let b = rest + (1.2 * M_PER_MM - rest) * k as f64 / 200.0;
        shape = g.try_shape(&[b; 3], &shape).expect("fk");
    }
    let contact_phi = 2.0 * (g.vertical_lengths()[0] / (2.0 * 22.0 * M_PER_MM)).asin();
    assert!((contact_phi - 2.149).abs() < 5e-4);
    assert!(shape.pose.translation.z < 0.2 * M_PER_MM);
    assert!((shape.pose.euler_xyz()[2] - contact_phi).abs() < 0.002, "{:?}", shape.pose.euler_xyz());
}

#[test]
fn t_m4_none_soft_and_the_frame_convention() {
    let g = ModuleGeometry::table21(Chirality::Ccw);
    let finals = final_shapes(&g, 1.0).expect("finals");
    let (_, rest, end) = &finals[0];
    assert_eq!(*end, SweepEnd::Rigid);
    let m = &rest.modules[0];
    assert!((m.d[2] / M_PER_MM - 38.5).abs() < 1e-12 && m.d[0].abs() < 1e-15);
    // Frame attached to the joints: phi = twist at rest; aligned frame: phi = 0 (T_m4).
    assert!((m.euler_xyz[2] - 0.1729).abs() < 1e-3);
    let aligned = ModuleGeometry::try_new(&ModuleGeometrySpec::table21(Chirality::Ccw, TopFrame::AlignedAtRest))
        .expect("geometry");
    assert!(aligned.rest_pose().euler_xyz().iter().all(|a| a.abs() < 1e-15));
    // Eight distinct final shapes.
    assert_eq!(finals.len(), 8);
    for (i, a) in finals.iter().enumerate() {
        for b in &finals[i + 1..] {
            let da = (a.1.end_pose().translation - b.1.end_pose().translation).norm();
            assert!(da > 1e-3, "{:?} and {:?} coincide", a.0, b.0);
        }
    }
}

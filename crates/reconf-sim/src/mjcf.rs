//! The same stack as a MuJoCo model (MJCF), built the way section 4.3 describes the thesis's
//! model: every link a body on ball joints at the lower plate, each diagonal two half-links
//! with the SVJ as a ball joint with stiffness between them, the top plate hung on its first
//! vertical and closed onto the other five links by `connect` equalities, the tendons as
//! spatial tendons through sites at the diagonals' ends, driven by position actuators whose
//! force range is tension-only. It is the peer that `benches/mujoco_peer.py` steps beside
//! [`crate::Sim`]: same geometry, masses, stiffnesses and payload. Contacts are left out (the
//! comparison is of free motion). Tube stiffness, where the stack has any, sits on the links'
//! lower ball joints and the top plate's joint only (the other top ends are equalities).

use std::fmt::Write as _;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use reconf_origami::Pose;
use reconf_origami::chain::compose_chain;

use crate::config::{PHYSICS_DT_S, SimConfig};
use crate::error::{Result, in_range, invalid};

/// Settings of the MuJoCo actuators and joints (the thesis prints none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MjcfOptions {
    /// Position gain of each tendon actuator, N/m.
    pub kp_n_per_m: f64,
    /// Velocity gain of each tendon actuator, N·s/m.
    pub kv_n_s_per_m: f64,
    /// Damping of every ball joint, N·m·s/rad.
    pub joint_damping: f64,
    /// Armature of every ball joint, kg·m^2: with less, the SVJ springs on gram-light
    /// half-links are unstable at dt = 0.01 s (MuJoCo integrates joint stiffness explicitly).
    pub armature: f64,
    /// `solimp` of the `connect` equalities: MuJoCo's default lets the loops stretch by
    /// millimetres under the tendons' buckling loads; this keeps them within about 0.1 mm.
    pub connect_solimp: [f64; 3],
}

impl Default for MjcfOptions {
    fn default() -> Self {
        MjcfOptions {
            kp_n_per_m: 2.0e3,
            kv_n_s_per_m: 20.0,
            joint_damping: 0.01,
            armature: 1e-4,
            connect_solimp: [0.9999, 0.99999, 0.0001],
        }
    }
}

/// Opens a link body at `pos` (in its parent's frame) on a ball joint of stiffness
/// `stiffness` (N·m/rad), with a capsule to `tip`; the caller closes it.
#[allow(clippy::too_many_arguments)]
fn open_link(
    x: &mut String,
    pad: &str,
    name: &str,
    pos: &Vector3<f64>,
    stiffness: f64,
    tip: &Vector3<f64>,
    radius: f64,
    mass: f64,
) {
    push(x, format_args!("{pad}<body name=\"{name}\" pos=\"{}\">\n", v(pos)));
    push(x, format_args!("{pad}  <joint type=\"ball\" stiffness=\"{stiffness}\"/>\n"));
    push(
        x,
        format_args!("{pad}  <geom type=\"capsule\" fromto=\"0 0 0 {}\" size=\"{radius}\" mass=\"{mass}\"/>\n", v(tip)),
    );
}

/// Closes the loop: `body`'s point `anchor` (its frame) stays on plate `k`.
fn connect(eq: &mut String, solimp: &str, body: &str, k: usize, anchor: &Vector3<f64>) {
    push(
        eq,
        format_args!(
            "    <connect solimp=\"{solimp}\" body1=\"{body}\" body2=\"plate{k}\" anchor=\"{}\"/>\n",
            v(anchor)
        ),
    );
}

/// Appends formatted text (writing to a `String` cannot fail).
fn push(s: &mut String, text: std::fmt::Arguments<'_>) {
    let _ = s.write_fmt(text);
}

fn v(p: &Vector3<f64>) -> String {
    format!("{:.9} {:.9} {:.9}", p.x, p.y, p.z)
}

fn quat(r: &Matrix3<f64>) -> String {
    let q = UnitQuaternion::from_matrix(r);
    format!("{:.12} {:.12} {:.12} {:.12}", q.w, q.i, q.j, q.k)
}

/// The MJCF text of `config`'s stack with SVJ stiffness `stiffness` (3N entries, N·m/rad).
pub fn mjcf(config: &SimConfig, stiffness: &[f64], options: &MjcfOptions) -> Result<String> {
    config.validate()?;
    let n = config.modules.len();
    if stiffness.len() != 3 * n {
        return Err(invalid(format!("{} stiffness entries for {n} modules (N·m/rad)", stiffness.len())));
    }
    for s in stiffness {
        in_range("stiffness (N·m/rad)", *s, 1e-6, crate::sim::MAX_STIFFNESS)?;
    }
    let rest: Vec<_> = config.modules.iter().map(|g| g.rest_shape()).collect();
    let poses: Vec<Pose> = compose_chain(&config.modules, &rest).iter().map(|r| r.top_in_base).collect();
    let gravity = if config.gravity { -9.81 } else { 0.0 };
    let mut x = String::new();
    let mut eq = String::new();
    let [d0, d1, width] = options.connect_solimp;
    let solimp = format!("{d0} {d1} {width}");
    push(&mut x, format_args!("<mujoco model=\"reconf-stack\">\n  <compiler angle=\"radian\" autolimits=\"true\"/>\n"));
    push(
        &mut x,
        format_args!(
            "  <option timestep=\"{PHYSICS_DT_S}\" integrator=\"implicitfast\" gravity=\"0 0 {gravity}\"/>\n  <default>\n    <geom contype=\"0\" conaffinity=\"0\"/>\n    <joint damping=\"{}\" armature=\"{}\"/>\n  </default>\n  <worldbody>\n",
            options.joint_damping, options.armature
        ),
    );
    // Open bodies are closed in reverse: the plate of module k sits inside module k's first
    // vertical, which sits inside plate k-1.
    let mut depth = 1usize;
    let mut below = Pose::IDENTITY;
    let mut tendon_sites: [Vec<String>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    for (k, g) in config.modules.iter().enumerate() {
        let off = Vector3::new(0.0, 0.0, g.plate_offset());
        let pad = "  ".repeat(depth + 1);
        let bottom = g.bottom_joints().map(|p| p + off);
        let top = g.top_joints().map(|q| q - off);
        let here = poses[k];
        // A point of this module's top plate in the frame of the plate below.
        let rb = below.rotation.transpose();
        let in_below = |p: &Vector3<f64>| rb * (here.transform_point(p) - below.translation);
        let m = &config.masses[k];
        let link = m.link_mass_kg.max(1e-6);
        let kt = g.tube_stiffness();
        // Links 1..6 of this module except the first vertical (the plate's parent).
        for l in 1..6 {
            let (a, b) = if l < 3 {
                (bottom[l], top[l])
            } else {
                let (p, q) = g.diagonal_ends(l - 3);
                (bottom[p], top[q])
            };
            let tip = in_below(&b) - a;
            let name = format!("m{k}_l{l}");
            let r = config.link_radius_m;
            if l < 3 {
                open_link(&mut x, &pad, &name, &a, kt, &tip, r, link);
                push(&mut x, format_args!("{pad}</body>\n"));
                connect(&mut eq, &solimp, &name, k, &tip);
            } else {
                let i = l - 3;
                let half = tip * 0.5;
                let (lo, hi) = (format!("{name}_lo"), format!("{name}_hi"));
                open_link(&mut x, &pad, &lo, &a, kt, &half, r, 0.5 * link);
                push(&mut x, format_args!("{pad}  <site name=\"{name}_a\"/>\n"));
                open_link(&mut x, &format!("{pad}  "), &hi, &half, stiffness[3 * k + i], &half, r, 0.5 * link);
                push(&mut x, format_args!("{pad}  </body>\n{pad}</body>\n"));
                connect(&mut eq, &solimp, &hi, k, &half);
                let (_, q) = g.diagonal_ends(i);
                tendon_sites[i].push(format!("{name}_a"));
                tendon_sites[i].push(format!("plate{k}_q{q}"));
            }
        }
        // The first vertical carries the plate.
        let tip0 = in_below(&top[0]) - bottom[0];
        open_link(&mut x, &pad, &format!("m{k}_l0"), &bottom[0], kt, &tip0, config.link_radius_m, link);
        let rel_t = rb * (here.translation - below.translation) - bottom[0];
        let rel_r = rb * here.rotation;
        push(&mut x, format_args!("{pad}  <body name=\"plate{k}\" pos=\"{}\" quat=\"{}\">\n", v(&rel_t), quat(&rel_r)));
        push(&mut x, format_args!("{pad}    <joint type=\"ball\" pos=\"{}\" stiffness=\"{kt}\"/>\n", v(&top[0])));
        let r = g.plate_circumradius();
        let t = g.plate_offset().max(1e-4);
        push(
            &mut x,
            format_args!(
                "{pad}    <geom type=\"cylinder\" size=\"{r} {}\" pos=\"0 0 {}\" mass=\"{}\"/>\n",
                0.5 * t,
                -0.5 * t,
                m.plate_mass_kg
            ),
        );
        for (j, q) in top.iter().enumerate() {
            push(&mut x, format_args!("{pad}    <site name=\"plate{k}_q{j}\" pos=\"{}\"/>\n", v(q)));
        }
        if k + 1 < n {
            let next = &config.masses[k + 1];
            push(
                &mut x,
                format_args!(
                    "{pad}    <geom type=\"cylinder\" size=\"{} {}\" pos=\"0 0 {}\" mass=\"{}\"/>\n",
                    config.modules[k + 1].plate_circumradius(),
                    0.5 * config.modules[k + 1].plate_offset().max(1e-4),
                    0.5 * config.modules[k + 1].plate_offset().max(1e-4),
                    next.plate_mass_kg
                ),
            );
        } else {
            push(&mut x, format_args!("{pad}    <site name=\"end_effector\"/>\n"));
            if let Some(p) = &config.payload {
                push(
                    &mut x,
                    format_args!(
                        "{pad}    <geom type=\"cylinder\" size=\"{} {}\" pos=\"0 0 {}\" mass=\"{}\"/>\n",
                        p.radius_m,
                        0.5 * p.height_m,
                        0.5 * p.height_m,
                        p.mass_kg
                    ),
                );
            }
        }
        below = here;
        depth += 2;
    }
    // Close the nesting: each module opened a vertical body and a plate body.
    for d in (1..depth).rev() {
        push(&mut x, format_args!("{}</body>\n", "  ".repeat(d)));
    }
    push(&mut x, format_args!("  </worldbody>\n  <equality>\n"));
    x.push_str(&eq);
    x.push_str("  </equality>\n  <tendon>\n");
    for (i, sites) in tendon_sites.iter().enumerate() {
        push(&mut x, format_args!("    <spatial name=\"tendon{}\" width=\"0.0005\">\n", i + 1));
        for s in sites {
            push(&mut x, format_args!("      <site site=\"{s}\"/>\n"));
        }
        x.push_str("    </spatial>\n");
    }
    x.push_str("  </tendon>\n  <actuator>\n");
    for i in 0..3 {
        push(
            &mut x,
            format_args!(
                "    <position name=\"motor{}\" tendon=\"tendon{}\" kp=\"{}\" kv=\"{}\" forcerange=\"{} 0\"/>\n",
                i + 1,
                i + 1,
                options.kp_n_per_m,
                options.kv_n_s_per_m,
                -config.tendon.max_tension_n
            ),
        );
    }
    x.push_str("  </actuator>\n</mujoco>\n");
    Ok(x)
}

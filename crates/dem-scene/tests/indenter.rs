//! `[[loading.indenter]]` builds the same indenter as the library's API: each
//! shape, its angles read in degrees, its defaults (axis `+z`, frictionless, margin from the
//! elements, the material's moduli), and a run of it whose held base takes the
//! indenter's force.

use std::path::Path;

use dem_geometry::indenter::{Indenter, IndenterShape};
use dem_integrate::Ramp;
use dem_scene::load_text;
use dem_sim::contact::IndenterContact;
use dem_sim::indentation::layer::{BondedLayer, Punch};
use dem_sim::{IndenterDrive, IndenterLoading};
use nalgebra::Vector3;

const HEAD: &str = r#"
[domain.packing]
shape = "box"
lengths = [0.02, 0.02, 0.01]
n = 1500
seed = 3

[material]
young_macro = 72e9
poisson_macro = 0.17
density = 3235.294

[solver]
steps = 10
"#;

fn indenter_of(table: &str) -> IndenterLoading {
    let text = format!("{HEAD}\n[[loading.indenter]]\n{table}");
    let scene = load_text(Path::new("s.toml"), &text, Some(Path::new("s.h5")))
        .unwrap_or_else(|e| panic!("{e}"));
    scene.indenter.expect("an indenter").loading
}

fn api(shape: IndenterShape, tip_radius: f64, young: f64, poisson: f64) -> IndenterLoading {
    IndenterLoading {
        contact: IndenterContact::new(
            Indenter::new(shape, tip_radius).unwrap(),
            young,
            poisson,
            dem_sim::contact::DEFAULT_STIFFNESS_FACTOR,
        )
        .unwrap(),
        tip: Vector3::new(0.0, 0.0, 0.006),
        axis: Vector3::z(),
        drive: IndenterDrive::Depth(Ramp::new(vec![[0.0, 0.0], [1e-4, 1e-3]]).unwrap()),
        margin: 0.0,
    }
}

#[test]
fn each_shape_is_the_apis() {
    let path = "tip = [0.0, 0.0, 0.006]\ndepth = [[0.0, 0.0], [1e-4, 1e-3]]";
    let deg = f64::to_radians;
    for (table, shape, rho) in [
        (
            "shape = \"sphere\"\nradius = 2e-3",
            IndenterShape::Sphere { radius: 2e-3 },
            0.0,
        ),
        (
            "shape = \"cone\"\nhalf_angle = 70.3\ntip_radius = 1e-5",
            IndenterShape::Cone {
                half_angle: deg(70.3),
            },
            1e-5,
        ),
        ("shape = \"vickers\"", IndenterShape::vickers(), 0.0),
        (
            "shape = \"berkovich\"\ntip_radius = 2e-5",
            IndenterShape::berkovich(),
            2e-5,
        ),
        (
            "shape = \"pyramid\"\nfaces = 3\nface_angle = 35.26",
            IndenterShape::Pyramid {
                faces: 3,
                face_angle: deg(35.26),
            },
            0.0,
        ),
    ] {
        assert_eq!(
            indenter_of(&format!("{table}\n{path}")),
            api(shape, rho, 72e9, 0.17),
            "{table}"
        );
    }
}

#[test]
fn the_keys_that_default_are_given_as_written() {
    let mut expected = api(IndenterShape::vickers(), 0.0, 70e9, 0.2);
    expected.contact = IndenterContact::new(
        Indenter::new(IndenterShape::vickers(), 0.0).unwrap(),
        70e9,
        0.2,
        2.5,
    )
    .unwrap();
    expected.axis = Vector3::new(0.0, 1.0, 1.0);
    expected.margin = 3e-4;
    let got = indenter_of(
        "shape = \"vickers\"\ntip = [0.0, 0.0, 0.006]\naxis = [0.0, 1.0, 1.0]\ndepth = [[0.0, 0.0], [1e-4, 1e-3]]\nmargin = 3e-4\ncontact_stiffness_factor = 2.5\nyoung = 70e9\npoisson = 0.2",
    );
    assert_eq!(got, expected);
    // A force drive in place of the depth.
    expected.drive = IndenterDrive::Force(Ramp::new(vec![[0.0, 0.0], [1e-4, 50.0]]).unwrap());
    let got = indenter_of(
        "shape = \"vickers\"\ntip = [0.0, 0.0, 0.006]\naxis = [0.0, 1.0, 1.0]\nforce = [[0.0, 0.0], [1e-4, 50.0]]\nmargin = 3e-4\ncontact_stiffness_factor = 2.5\nyoung = 70e9\npoisson = 0.2",
    );
    assert_eq!(got, expected);
    // Friction, frictionless unless given.
    expected.contact = expected.contact.with_friction(0.25).unwrap();
    let got = indenter_of(
        "shape = \"vickers\"\ntip = [0.0, 0.0, 0.006]\naxis = [0.0, 1.0, 1.0]\nforce = [[0.0, 0.0], [1e-4, 50.0]]\nmargin = 3e-4\ncontact_stiffness_factor = 2.5\nyoung = 70e9\npoisson = 0.2\nfriction = 0.25",
    );
    assert_eq!(got, expected);
}

/// A sphere pressed into a block whose base is held, damped towards rest at
/// the deepest: the base's reaction is the indenter's force, to what is left of
/// the motion (below 1e-4 of it after the hold; 4e-14 measured). The first contacts
/// of a damped run are where the balance's relative error is largest (the
/// trapezoid at a contact's onset against little work done): without
/// [`dem_sim::Energies::allowance`] this run stops there as unstable.
#[test]
fn a_scene_indentation_loads_the_held_base() {
    let text = format!(
        r#"{}
[[loading.conditions]]
elements = {{ half_space = {{ point = [0.0, 0.0, -0.0042], normal = [0.0, 0.0, -1.0] }} }}
fixed = true

[[loading.probes]]
name = "base"
elements = {{ half_space = {{ point = [0.0, 0.0, -0.0042], normal = [0.0, 0.0, -1.0] }} }}
quantity = "reaction"

[[loading.indenter]]
shape = "sphere"
radius = 5e-3
tip = [0.0, 0.0, 0.0052]
depth = [[0.0, 0.0], [1.5e-4, 5e-4], [3e-4, 5e-4]]
"#,
        HEAD.replace(
            "steps = 10",
            "duration = 3e-4\ndamping = \"local_non_viscous\"\ndamping_coefficient = 0.7"
        )
    );
    let dir = tempfile::tempdir().unwrap();
    let scene_path = dir.path().join("s.toml");
    let out = dir.path().join("s.h5");
    let scene = load_text(&scene_path, &text, Some(&out)).unwrap_or_else(|e| panic!("{e}"));
    let mut run = scene.build().unwrap_or_else(|e| panic!("{e}"));
    let end = run.run(&mut dem_sim::Discard).unwrap();
    let o = end.last.unwrap();
    let i = o.indenter.unwrap();
    let base_z = o.probes[2];
    assert!(i.contacts >= 3, "{i:?}");
    assert!(
        ((i.force - base_z) / i.force).abs() < 1e-4,
        "indenter {} N, base reaction {base_z} N",
        i.force
    );
}

/// The loading of the 4 000-element block held at its base
/// (`data/scenes/hertz_block.toml`) pressed 1.2 mm past first contact.
struct Block {
    /// `(depth past first contact, force)` rows of the loading.
    curve: Vec<[f64; 2]>,
    /// The layer bonded to a rigid base that the block stands for: from the
    /// surface (where the tip first touches) down to the held elements'
    /// plane, with the material's Poisson's ratio and the contact's modulus.
    layer: BondedLayer,
    /// The elements' mean radius (m).
    radius: f64,
}

/// The shipped block under its 10 mm sphere, or under `shape` (the scene's
/// lines for another indenter), at a contact stiffness factor.
fn block(shape: Option<&str>, factor: f64) -> Block {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes/hertz_block.toml");
    let depth = "depth = [[0.0, 0.0], [2.0e-4, 1.2e-3]]";
    let sphere = "shape = \"sphere\"\nradius = 0.01";
    let text = std::fs::read_to_string(shipped).unwrap();
    assert!(
        text.contains(depth) && text.contains(sphere),
        "the shipped scene's indenter moved"
    );
    let text = text
        .replace(
            depth,
            &format!("{depth}\ncontact_stiffness_factor = {factor}"),
        )
        .replace(sphere, shape.unwrap_or(sphere));
    let scene = load_text(Path::new("h.toml"), &text, Some(Path::new("h.h5")))
        .unwrap_or_else(|e| panic!("{e}"));
    let loading = scene.indenter.as_ref().unwrap().loading.clone();
    let mut run = scene.build().unwrap_or_else(|e| panic!("{e}"));
    let first = run.simulation.indenter_first_contact().unwrap();
    let radii = run.simulation.sample().radii();
    let radius = radii.iter().sum::<f64>() / radii.len() as f64;
    struct Curve(Vec<[f64; 2]>, f64);
    impl dem_sim::Observer for Curve {
        type Error = std::convert::Infallible;
        fn series(
            &mut self,
            _: &mut dem_sim::Simulation,
            o: &dem_sim::Observation,
        ) -> Result<(), Self::Error> {
            let i = o.indenter.unwrap();
            self.0.push([i.depth - self.1, i.force]);
            Ok(())
        }
        fn frame(&mut self, _: &mut dem_sim::Simulation) -> Result<(), Self::Error> {
            Ok(())
        }
        fn checkpoint(&mut self, _: &mut dem_sim::Simulation) -> Result<(), Self::Error> {
            Ok(())
        }
    }
    let mut curve = Curve(Vec::new(), first);
    run.run(&mut curve).unwrap();
    let c = &loading.contact;
    let thickness = loading.tip.z - first + 0.0045;
    Block {
        curve: curve.0,
        layer: BondedLayer::new(thickness, 0.17, c.modulus() / c.factor()).unwrap(),
        radius,
    }
}

/// The exponent of the least-squares fit `P = C h^m` over the upper 70 % of
/// the depth.
fn exponent(curve: &[[f64; 2]]) -> f64 {
    let h_max = curve.iter().map(|p| p[0]).fold(0.0, f64::max);
    let pts: Vec<(f64, f64)> = curve
        .iter()
        .filter(|p| p[0] > 0.3 * h_max && p[1] > 0.0)
        .map(|p| (p[0].ln(), p[1].ln()))
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// The contact stands for a rigid indenter: as its stiffness factor grows, the
/// force at the deepest rises to a limit, each fourfold stiffer contact adding
/// less than half what the previous one did (measured 0.49, 0.41, 0.38 from
/// factor 1 to 256: docs/indentation.md), and at the default factor the curve
/// is Hertz's in shape: `P ~ h^m` with `m` within 0.1 of 3/2 (1.537 measured;
/// 1.77 at factor 1, where the contacts' own compliance bends it). Its force
/// at the deepest is Hertz's on a bonded layer as thick as the block above its
/// held base (`BondedLayer`: 1.41 times the half-space's at this contact
/// radius over thickness, 0.40) to 3 % (0.982 measured; 0.991 on 16 000
/// elements, docs/indentation.md).
#[test]
fn a_stiffer_contact_converges_to_the_rigid_indenters_hertzian_curve() {
    let sphere = Punch::Sphere { radius: 0.01 };
    let at = |f: f64| {
        let b = block(None, f);
        let [h, force] = *b.curve.last().unwrap();
        let hertz = b.layer.at_depth(sphere, h).unwrap().force;
        (b.curve, force, hertz)
    };
    let (_, f4, _) = at(4.0);
    let (_, f16, _) = at(16.0);
    let (c64, f64_, hertz) = at(dem_sim::contact::DEFAULT_STIFFNESS_FACTOR);
    assert!(f4 < f16 && f16 < f64_, "{f4} {f16} {f64_}");
    assert!(f64_ - f16 < 0.5 * (f16 - f4), "{f4} {f16} {f64_}");
    let m = exponent(&c64);
    assert!((m - 1.5).abs() < 0.1, "exponent {m}");
    let ratio = f64_ / hertz;
    assert!(
        (ratio - 1.0).abs() < 0.03,
        "force over Hertz's on the layer {ratio}"
    );
}

/// A sharp cone (70.3 deg, the Vickers pyramid's equivalent) on the same
/// block is Sneddon's cone on the bonded layer at a depth deeper than the one
/// measured from first contact by a fraction of an element radius: the tip
/// cannot enter the packing between its elements' centres, so it acts as one
/// blunted to about an element (docs/indentation.md, "Against Sneddon on a
/// bonded layer"). Over the upper 70 % of the depth, the depth at which the
/// layer's Sneddon force is the measured one, `h_eq = h sqrt(P / P_layer(h))`,
/// is a straight line in `h` to 0.5 % of the depth; its slope (the square
/// root of the modulus seen) is 1 within 5 % (0.973 measured) and its
/// intercept between 0.1 and 0.7 mean radii (0.45 here; 0.40 and 0.16 on
/// 16 000 and 64 000 elements, as the tip lands on the top layer): a
/// discreteness error in the depth, so one that falls as the radius over the
/// depth.
#[test]
fn a_sharp_cone_is_sneddons_on_the_layer_blunted_by_an_element() {
    let cone = Punch::Cone {
        half_angle: 70.3f64.to_radians(),
    };
    let b = block(
        Some("shape = \"cone\"\nhalf_angle = 70.3"),
        dem_sim::contact::DEFAULT_STIFFNESS_FACTOR,
    );
    let line = b.layer.equivalent_depth(cone, &b.curve).unwrap();
    let (slope, shift) = (line.slope, line.shift);
    for p in &line.points {
        let off = p[1] - (slope * p[0] + shift);
        assert!(off.abs() < 5e-3 * p[0], "{p:?}: {off} m off the line");
    }
    assert!((slope - 1.0).abs() < 0.05, "slope {slope}");
    let radii = shift / b.radius;
    assert!((0.1..0.7).contains(&radii), "shift {radii} mean radii");
}

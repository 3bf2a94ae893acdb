//! A sphere under a ramped hydrostatic pressure over emulated ranks: the membrane
//! run by every rank on the surface elements gathered from all of them, the beams
//! on each rank's bonds after the halo, each rank integrating its own elements.
//! After many damped steps the state, the membrane's volume and the pressure's
//! work are the serial run's, bit for bit, on every rank.

mod common;

use common::{Rank, RankFold, Serial, integrator, partition};
use dem_bonds::LoadBuffers;
use dem_decomp::{Emulated, Subdomain, Transport};
use dem_geometry::surface::{Membrane, Surface};
use dem_integrate::{Elements, ForceField, LoadError};
use dem_sim::Material;
use nalgebra::Vector3;

/// The pressure (Pa) at `t`: ramped to 2 GPa over `ramp` seconds.
fn pressure(t: f64, ramp: f64) -> f64 {
    2e9 * (t / ramp).min(1.0)
}

/// The pressure's work by the trapezoid over each step, as `dem-sim` sums it.
#[derive(Default)]
struct Work {
    last: Option<(f64, f64)>,
    work: f64,
}

impl Work {
    fn add(&mut self, p: f64, volume: f64) {
        if let Some((p0, v0)) = self.last {
            self.work -= 0.5 * (p0 + p) * (volume - v0);
        }
        self.last = Some((p, volume));
    }
}

/// The serial field: the beams, then the membrane on the whole sample.
struct SerialPressure<'a> {
    beams: Serial<'a>,
    surface: &'a Surface,
    membrane: Membrane,
    ramp: f64,
    work: Work,
}

impl ForceField for SerialPressure<'_> {
    fn loads(
        &mut self,
        step: u64,
        time: f64,
        el: &Elements,
        f: &mut [Vector3<f64>],
        t: &mut [Vector3<f64>],
    ) -> Result<(), LoadError> {
        self.beams.loads(step, time, el, f, t)?;
        let p = pressure(time, self.ramp);
        let v = self
            .surface
            .add_pressure_forces(&el.position, p, &mut self.membrane, f);
        self.work.add(p, v);
        Ok(())
    }
}

/// A rank's field: its beams, then the membrane on the surface elements gathered
/// from every rank (slot order is element order, and the ranks hold ascending
/// ranges, so the gather in rank order is slot order).
struct RankPressure<'a, T: Transport> {
    beams: Rank<'a, T>,
    surface: &'a Surface,
    /// This rank's surface elements: their slots and their indices among its own.
    slots: std::ops::Range<usize>,
    first: u32,
    membrane: Membrane,
    forces: Vec<Vector3<f64>>,
    ramp: f64,
    work: Work,
    volume: f64,
}

impl<T: Transport> ForceField for RankPressure<'_, T> {
    fn loads(
        &mut self,
        step: u64,
        time: f64,
        el: &Elements,
        f: &mut [Vector3<f64>],
        t: &mut [Vector3<f64>],
    ) -> Result<(), LoadError> {
        self.beams.loads(step, time, el, f, t)?;
        let own: Vec<f64> = self.surface.vertices[self.slots.clone()]
            .iter()
            .flat_map(|&g| el.position[(g - self.first) as usize].iter().copied())
            .collect();
        let all = self.beams.transport.all_gather(&own)?;
        let centres: Vec<Vector3<f64>> = all
            .iter()
            .flat_map(|v| v.chunks_exact(3).map(Vector3::from_column_slice))
            .collect();
        let p = pressure(time, self.ramp);
        let v = self.surface.pressure_forces_by_slot(
            &centres,
            p,
            &mut self.membrane,
            &mut self.forces,
        )?;
        for k in self.slots.clone() {
            f[(self.surface.vertices[k] - self.first) as usize] += self.forces[k];
        }
        self.work.add(p, v);
        self.volume = v;
        Ok(())
    }
}

#[test]
fn a_pressure_run_over_ranks_is_the_serial_run_bit_for_bit() {
    let n = 8000;
    let sample = dem_fixtures::sphere(n, 0.01, 5);
    let surface = sample.surface().unwrap();
    let bonds = sample.beams(&Material::TABLE_I).unwrap();
    let (x, r) = (sample.positions(), sample.radii());
    let dt = common::safe_dt(r, &bonds);
    let steps = 200;
    let ramp = 150.0 * dt;
    let density = Material::TABLE_I.density;

    let mut serial = Elements::spheres(x, r, density);
    let mut field = SerialPressure {
        beams: Serial {
            bonds: &bonds,
            inc: bonds.incidence(n),
            buffers: LoadBuffers::default(),
        },
        surface: &surface,
        membrane: Membrane::default(),
        ramp,
        work: Work::default(),
    };
    let mut it = integrator(dt);
    it.initialize(&mut serial, &mut field).unwrap();
    it.advance(&mut serial, &mut field, steps, |_| true)
        .unwrap();
    let v0 = surface.membrane_volume(x);
    let volume = surface.membrane_volume(&serial.position);
    // The pressure squeezed the sphere and did work on it.
    assert!(volume < v0 && field.work.work > 0.0, "{volume} {v0}");
    let serial_sums = [field.work.work, volume, it.dissipated, it.kick_gap];

    let plan = bonds.segment_bounds(n);
    for ranks in [2, 3, 4] {
        let part = partition(&bonds, n, ranks);
        let subs: Vec<Subdomain> = (0..ranks)
            .map(|k| Subdomain::build(&part, &bonds.pairs, k).unwrap())
            .collect();
        let results: Vec<(Elements, [f64; 4])> = std::thread::scope(|s| {
            let handles: Vec<_> = subs
                .iter()
                .zip(
                    Emulated::world(ranks)
                        .into_iter()
                        .zip(Emulated::world(ranks)),
                )
                .map(|(sub, (transport, sums))| {
                    let (bonds, plan, surface) = (&bonds, &plan, &surface);
                    s.spawn(move || {
                        let own = sub.owned();
                        let v = &surface.vertices;
                        let slots = v.partition_point(|&g| g < own.start)
                            ..v.partition_point(|&g| g < own.end);
                        let mut field = RankPressure {
                            beams: Rank::new(sub, bonds, plan, transport),
                            surface,
                            slots,
                            first: own.start,
                            membrane: Membrane::default(),
                            forces: Vec::new(),
                            ramp,
                            work: Work::default(),
                            volume: 0.0,
                        };
                        let range = own.start as usize..own.end as usize;
                        let mut el = Elements::spheres(&x[range.clone()], &r[range], density);
                        let mut it = integrator(dt);
                        it.initialize(&mut el, &mut field).unwrap();
                        let mut fold = RankFold { transport: sums };
                        it.advance_folded(&mut el, &mut field, steps, |_| true, &mut fold)
                            .unwrap();
                        let sums = [field.work.work, field.volume, it.dissipated, it.kick_gap];
                        (el, sums)
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        common::assert_gathered(
            results.iter().map(|r| &r.0),
            &serial,
            &format!("{ranks} ranks"),
        );
        for (k, (_, sums)) in results.iter().enumerate() {
            for (name, (a, b)) in ["pressure work", "membrane volume", "dissipated", "kick gap"]
                .iter()
                .zip(sums.iter().zip(&serial_sums))
            {
                assert_eq!(a.to_bits(), b.to_bits(), "{ranks} ranks, rank {k}: {name}");
            }
        }
    }
}

/// The membrane by slot refuses centres that are not one per surface element.
#[test]
fn the_membrane_by_slot_wants_one_centre_per_surface_element() {
    let sample = dem_fixtures::sphere(2000, 0.01, 5);
    let surface = sample.surface().unwrap();
    let nv = surface.vertices.len();
    let centres = vec![Vector3::zeros(); nv - 1];
    let e = surface
        .pressure_forces_by_slot(&centres, 1e9, &mut Membrane::default(), &mut Vec::new())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("{nv} of them, {} centres", nv - 1)),
        "{e}"
    );
}

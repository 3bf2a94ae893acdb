//! Time steps over emulated ranks: each rank integrates its own elements with the
//! serial integrator, its loads from its bonds after the halo; after many steps of
//! a vibrating, damped sphere every element's position, velocity, orientation and
//! spin are the serial run's, bit for bit.

mod common;

use common::{Rank, Serial, elements, integrator, partition};
use dem_bonds::LoadBuffers;
use dem_decomp::{Emulated, Subdomain};
use dem_integrate::Elements;
use dem_sim::Material;
use nalgebra::{UnitQuaternion, Vector3};

#[test]
fn steps_over_ranks_are_the_serial_steps_bit_for_bit() {
    let n = 8000;
    let sample = dem_fixtures::sphere(n, 0.01, 5);
    let bonds = sample.beams(&Material::TABLE_I).unwrap();
    let (x, r) = (sample.positions(), sample.radii());
    let dt = common::safe_dt(r, &bonds);
    let steps = 200;

    let mut serial = elements(x, r, 0..n);
    let mut field = Serial {
        bonds: &bonds,
        inc: bonds.incidence(n),
        buffers: LoadBuffers::default(),
    };
    let mut it = integrator(dt);
    it.initialize(&mut serial, &mut field).unwrap();
    it.advance(&mut serial, &mut field, steps, |_| true)
        .unwrap();
    // The beams did work: the state moved away from the initial one.
    let start = elements(x, r, 0..n);
    assert!(
        serial
            .velocity
            .iter()
            .zip(&start.velocity)
            .all(|(a, b)| a != b)
    );

    let plan = bonds.segment_bounds(n);
    for ranks in [2, 3, 4] {
        let part = partition(&bonds, n, ranks);
        let subs: Vec<Subdomain> = (0..ranks)
            .map(|k| Subdomain::build(&part, &bonds.pairs, k).unwrap())
            .collect();
        let states: Vec<Elements> = std::thread::scope(|s| {
            let handles: Vec<_> = subs
                .iter()
                .zip(Emulated::world(ranks))
                .map(|(sub, transport)| {
                    let (bonds, plan) = (&bonds, &plan);
                    s.spawn(move || {
                        let mut field = Rank::new(sub, bonds, plan, transport);
                        let own = sub.owned();
                        let mut el = elements(x, r, own.start as usize..own.end as usize);
                        let mut it = integrator(dt);
                        it.initialize(&mut el, &mut field).unwrap();
                        it.advance(&mut el, &mut field, steps, |_| true).unwrap();
                        el
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let bits3 = |v: &[Vector3<f64>]| -> Vec<u64> {
            v.iter()
                .flat_map(|a| a.iter().map(|c| c.to_bits()))
                .collect()
        };
        let bits4 = |v: &[UnitQuaternion<f64>]| -> Vec<u64> {
            v.iter()
                .flat_map(|a| a.coords.iter().map(|c| c.to_bits()))
                .collect()
        };
        let cat3 = |get: fn(&Elements) -> &Vec<Vector3<f64>>| -> Vec<u64> {
            states.iter().flat_map(|e| bits3(get(e))).collect()
        };
        assert_eq!(
            cat3(|e| &e.position),
            bits3(&serial.position),
            "{ranks} ranks: positions"
        );
        assert_eq!(
            cat3(|e| &e.velocity),
            bits3(&serial.velocity),
            "{ranks} ranks: velocities"
        );
        assert_eq!(
            cat3(|e| &e.angular_velocity),
            bits3(&serial.angular_velocity),
            "{ranks} ranks: spins"
        );
        let q: Vec<u64> = states.iter().flat_map(|e| bits4(&e.orientation)).collect();
        assert_eq!(q, bits4(&serial.orientation), "{ranks} ranks: orientations");
    }
}

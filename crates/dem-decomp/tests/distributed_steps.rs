//! Time steps over emulated ranks: each rank integrates its own elements with the
//! serial integrator, its loads from its bonds after the halo; after many steps of
//! a vibrating, damped sphere every element's position, velocity, orientation and
//! spin are the serial run's, bit for bit, and so are the integrator's sums over
//! the elements (the damping's energy, the kick gap), folded from every rank's
//! tiles.

mod common;

use common::{Rank, RankFold, Serial, elements, integrator, partition};
use dem_bonds::LoadBuffers;
use dem_decomp::{Emulated, Subdomain};
use dem_integrate::Elements;
use dem_sim::Material;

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
    let (serial_it_dissipated, serial_kick_gap) = (it.dissipated, it.kick_gap);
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
        // Every rank starts on a tile of the integrator, as the segments of the
        // load pass do: its tiles are the serial run's.
        assert!((dem_bonds::set::SEGMENT_ALIGN as usize).is_multiple_of(dem_integrate::TILE));
        assert!(
            subs.iter()
                .all(|s| (s.owned().start as usize).is_multiple_of(dem_integrate::TILE))
        );
        let (states, sums): (Vec<Elements>, Vec<[f64; 2]>) = std::thread::scope(|s| {
            let handles: Vec<_> = subs
                .iter()
                .zip(
                    Emulated::world(ranks)
                        .into_iter()
                        .zip(Emulated::world(ranks)),
                )
                .map(|(sub, (transport, sums))| {
                    let (bonds, plan) = (&bonds, &plan);
                    s.spawn(move || {
                        let mut field = Rank::new(sub, bonds, plan, transport);
                        let own = sub.owned();
                        let mut el = elements(x, r, own.start as usize..own.end as usize);
                        let mut it = integrator(dt);
                        it.initialize(&mut el, &mut field).unwrap();
                        let mut fold = RankFold { transport: sums };
                        it.advance_folded(&mut el, &mut field, steps, |_| true, &mut fold)
                            .unwrap();
                        (el, [it.dissipated, it.kick_gap])
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).unzip()
        });
        assert!(serial_it_dissipated > 0.0);
        for (k, s) in sums.iter().enumerate() {
            assert_eq!(
                s[0].to_bits(),
                serial_it_dissipated.to_bits(),
                "{ranks} ranks, rank {k}: the damping's energy"
            );
            assert_eq!(
                s[1].to_bits(),
                serial_kick_gap.to_bits(),
                "{ranks} ranks, rank {k}: the kick gap"
            );
        }

        common::assert_gathered(states.iter(), &serial, &format!("{ranks} ranks"));
    }
}

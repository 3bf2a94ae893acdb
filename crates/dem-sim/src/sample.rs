//! The initial sample: elements and their bonds, checked where they enter.

use dem_bonds::{BeamBonds, BeamSection, BondError};
use dem_geometry::surface::{Exposure, Surface, TOUCH};
use dem_geometry::{BondParams, PackingParams, create_bonds, pack_observed};
use nalgebra::{UnitQuaternion, Vector3};

use crate::material::Material;

/// What is wrong with a sample given to the library.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleError {
    /// Parts that do not make a sample (`dem_geometry::check_sample_parts`).
    #[error(transparent)]
    Parts(#[from] dem_geometry::PartsError),
    #[error("bond {bond}: elements {i} and {j} have the same centre, so the bond has no length")]
    /// A listed bond between two elements at the same centre.
    Coincident {
        /// Which bond.
        bond: usize,
        /// Its end 1.
        i: u32,
        /// Its end 2.
        j: u32,
    },
    #[error("the packing: {0}")]
    /// The packer or the bond creation refused.
    Packing(#[from] dem_geometry::GeometryError),
}

/// Elements (centres, radii, boundary flags) and bonds (pairs, rest lengths): what
/// a run starts from, and what its run file stores.
#[derive(Clone, Debug)]
pub struct Sample {
    positions: Vec<Vector3<f64>>,
    radii: Vec<f64>,
    boundary: Vec<bool>,
    pairs: Vec<[u32; 2]>,
    rest_length: Vec<f64>,
    seed: Option<u64>,
    /// The elements' exposures (`dem_geometry::surface`), found when first asked:
    /// the skin and the pressure surface both start from them.
    exposures: std::sync::OnceLock<Vec<Exposure>>,
}

impl PartialEq for Sample {
    /// The same elements, bonds and seed (what is cached does not count).
    fn eq(&self, other: &Sample) -> bool {
        (
            &self.positions,
            &self.radii,
            &self.boundary,
            &self.pairs,
            &self.rest_length,
            self.seed,
        ) == (
            &other.positions,
            &other.radii,
            &other.boundary,
            &other.pairs,
            &other.rest_length,
            other.seed,
        )
    }
}

impl Sample {
    /// A sample from its parts, checked: matching lengths, finite centres, radii
    /// and rest lengths `> 0`, each pair two different elements, bonded once.
    pub fn new(
        positions: Vec<Vector3<f64>>,
        radii: Vec<f64>,
        boundary: Vec<bool>,
        pairs: Vec<[u32; 2]>,
        rest_length: Vec<f64>,
    ) -> Result<Sample, SampleError> {
        Sample::check(&positions, &radii, &boundary, &pairs, &rest_length)?;
        Ok(Sample {
            positions,
            radii,
            boundary,
            pairs,
            rest_length,
            seed: None,
            exposures: Default::default(),
        })
    }

    /// The checks of [`new`](Self::new) without building the sample
    /// (`dem_geometry::check_sample_parts`, for readers of files that keep the parts).
    pub fn check(
        positions: &[Vector3<f64>],
        radii: &[f64],
        boundary: &[bool],
        pairs: &[[u32; 2]],
        rest_length: &[f64],
    ) -> Result<(), SampleError> {
        Ok(dem_geometry::check_sample_parts(
            positions,
            radii,
            boundary,
            pairs,
            rest_length,
        )?)
    }

    /// Packs a domain and bonds it (`dem-geometry`): what `dem pack` makes.
    pub fn pack(packing: &PackingParams, bonds: &BondParams) -> Result<Sample, SampleError> {
        Sample::pack_until(packing, bonds, || true)
    }

    /// [`pack`](Self::pack) that stops with
    /// [`GeometryError::Interrupted`](dem_geometry::GeometryError::Interrupted) as
    /// soon as `go_on` answers `false` (it is asked before every iteration).
    pub fn pack_until(
        packing: &PackingParams,
        bonds: &BondParams,
        go_on: impl Fn() -> bool,
    ) -> Result<Sample, SampleError> {
        Sample::pack_observed(packing, bonds, |_| {}, go_on)
    }

    /// [`pack_until`](Self::pack_until), handing `observe` the compaction's
    /// progress (iteration, residual force) as it goes.
    pub fn pack_observed(
        packing: &PackingParams,
        bonds: &BondParams,
        observe: impl FnMut(&dem_geometry::PackingStats),
        go_on: impl Fn() -> bool,
    ) -> Result<Sample, SampleError> {
        let p = pack_observed(packing, observe, go_on)?;
        let b = create_bonds(&p.positions, &p.radii, &p.boundary, bonds)?;
        Sample::new(p.positions, p.radii, p.boundary, b.pairs, b.rest_length)
            .map(|s| s.with_seed(packing.seed))
    }

    /// Listed elements and bonds: rest lengths are the distances of the centres,
    /// and the boundary elements are those whose centre lies within one mean
    /// diameter of the elements' outer envelope
    /// ([`boundary_flags`](dem_geometry::surface::boundary_flags)).
    pub fn listed(
        positions: Vec<Vector3<f64>>,
        radii: Vec<f64>,
        pairs: Vec<[u32; 2]>,
    ) -> Result<Sample, SampleError> {
        let n = positions.len();
        // Checked first with placeholder lengths, so that the distances below are
        // taken between existing elements.
        Sample::check(
            &positions,
            &radii,
            &vec![false; n],
            &pairs,
            &vec![1.0; pairs.len()],
        )?;
        let exposures = dem_geometry::surface::exposures(&positions, &radii);
        let r_mean = radii.iter().sum::<f64>() / n as f64;
        let boundary = exposures
            .iter()
            .zip(&radii)
            .map(|(e, r)| e.depth + r < 2.0 * r_mean)
            .collect();
        let rest_length: Vec<f64> = pairs
            .iter()
            .map(|&[i, j]| (positions[j as usize] - positions[i as usize]).norm())
            .collect();
        if let Some(b) = rest_length.iter().position(|&l| l <= 0.0) {
            let [i, j] = pairs[b];
            return Err(SampleError::Coincident { bond: b, i, j });
        }
        let sample = Sample::new(positions, radii, boundary, pairs, rest_length)?;
        let _ = sample.exposures.set(exposures);
        Ok(sample)
    }

    /// Each element's exposure: how far its outermost point lies below the
    /// envelope of the elements around it, in its best direction
    /// ([`dem_geometry::surface::exposures`]). Found when first asked (0.3 s at
    /// 20 000 elements), then kept.
    pub fn exposures(&self) -> &[Exposure] {
        self.exposures
            .get_or_init(|| dem_geometry::surface::exposures(&self.positions, &self.radii))
    }

    /// Whether each element is on the specimen's outer surface: locally outermost
    /// within [`TOUCH`] mean radii (the layer that rests against a packing's
    /// wall). The pressure surface runs through these; bonds joining two of them
    /// are the skin ([`Material::skin`]).
    pub fn surface_elements(&self) -> Vec<bool> {
        let r_mean = self.radii.iter().sum::<f64>() / self.len() as f64;
        self.exposures()
            .iter()
            .map(|e| e.depth <= TOUCH * r_mean)
            .collect()
    }

    /// The specimen's outer surface (the pressure's membrane), from the kept
    /// exposures.
    pub fn surface(&self) -> Result<Surface, dem_geometry::GeometryError> {
        Surface::from_exposures(&self.positions, &self.radii, self.exposures())
    }

    /// The sample's beams of one material, created with the elements unrotated:
    /// what tests, benches and drivers that step beams alone start from.
    pub fn beams(&self, material: &Material) -> Result<BeamBonds, BondError> {
        self.beams_in(material, &vec![UnitQuaternion::identity(); self.len()])
    }

    /// [`beams`](Self::beams) created in the given orientations (so that they
    /// stress nothing).
    pub fn beams_in(
        &self,
        m: &Material,
        orientations: &[UnitQuaternion<f64>],
    ) -> Result<BeamBonds, BondError> {
        BeamBonds::create(&self.pairs, self.sections(m), &self.positions, orientations)
    }

    /// The section of each bond in material `m` (`r_mu = r_tilde` times the mean
    /// radius of its ends; `E_mu` times the skin factor for the bonds of the skin,
    /// [`modulus_factors`](Self::modulus_factors)), in the order of
    /// [`pairs`](Self::pairs).
    pub fn sections(&self, m: &Material) -> Vec<BeamSection> {
        let r = &self.radii;
        let factors = self.modulus_factors(m.skin);
        self.pairs
            .iter()
            .zip(&self.rest_length)
            .zip(&factors)
            .map(|((&[i, j], &l), &f)| {
                BeamSection::new(
                    l,
                    r[i as usize],
                    r[j as usize],
                    m.r_tilde,
                    m.young * f,
                    m.poisson,
                )
            })
            .collect()
    }

    /// Each bond's modulus over the material's: `skin` for the bonds joining two
    /// surface elements ([`Material::skin`]), 1 for the others. A sample with no
    /// interior element (a chain, a lattice of a few elements: a structure, not a
    /// continuum with a skin) has no skin: all 1.
    pub fn modulus_factors(&self, skin: f64) -> Vec<f64> {
        if skin == 1.0 {
            return vec![1.0; self.pairs.len()];
        }
        let s = self.surface_elements();
        if s.iter().all(|&on| on) {
            return vec![1.0; self.pairs.len()];
        }
        self.pairs
            .iter()
            .map(|&[i, j]| {
                if s[i as usize] && s[j as usize] {
                    skin
                } else {
                    1.0
                }
            })
            .collect()
    }

    /// Records the packing seed the sample was made with.
    pub fn with_seed(mut self, seed: u64) -> Sample {
        self.seed = Some(seed);
        self
    }

    /// Element centres (m).
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.positions
    }
    /// Element radii (m).
    pub fn radii(&self) -> &[f64] {
        &self.radii
    }
    /// Whether each element is within one mean diameter of the domain surface.
    pub fn boundary(&self) -> &[bool] {
        &self.boundary
    }
    /// The fraction of elements that are [`boundary`](Self::boundary) elements: what
    /// the shape correction `c` of Eq. 17 follows, whatever the shape.
    pub fn boundary_fraction(&self) -> f64 {
        self.boundary.iter().filter(|&&b| b).count() as f64 / self.len().max(1) as f64
    }
    /// Bonded pairs `[i, j]`.
    pub fn pairs(&self) -> &[[u32; 2]] {
        &self.pairs
    }
    /// Each bond's rest length at creation (m).
    pub fn rest_length(&self) -> &[f64] {
        &self.rest_length
    }
    /// The packing seed, when the sample was generated.
    pub fn seed(&self) -> Option<u64> {
        self.seed
    }
    /// Element count.
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    /// Never true for a checked sample (at least 2 elements).
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
    /// Bond count.
    pub fn bonds(&self) -> usize {
        self.pairs.len()
    }
}

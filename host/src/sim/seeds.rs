//! Scene seeds in disjoint spaces: the top two bits of a scene seed name its space (train,
//! val, ped, driving evaluation), so that no two splits can ever share a scene, whatever
//! seeds the user passes.

/// A space of scene seeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SeedSpace {
    /// Training scenes.
    Train = 0,
    /// Validation scenes.
    Val = 1,
    /// The pedestrian generalisation split.
    Ped = 2,
    /// Routes of `drivelm sim-eval`.
    Eval = 3,
}

/// SplitMix64's finaliser: a bijection on u64 with good diffusion.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of scene `index` of a run with user seed `seed` in `space`.
pub fn scene_seed(space: SeedSpace, seed: u64, index: u64) -> u64 {
    let body = mix(mix(seed).wrapping_add(index.wrapping_mul(0x9e37_79b9_7f4a_7c15))) >> 2;
    ((space as u64) << 62) | body
}

/// The space a scene seed belongs to.
pub fn space_of(scene_seed: u64) -> SeedSpace {
    match scene_seed >> 62 {
        0 => SeedSpace::Train,
        1 => SeedSpace::Val,
        2 => SeedSpace::Ped,
        _ => SeedSpace::Eval,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spaces_never_overlap() {
        for seed in [0u64, 1, 42, u64::MAX] {
            for i in 0..100 {
                for space in [
                    SeedSpace::Train,
                    SeedSpace::Val,
                    SeedSpace::Ped,
                    SeedSpace::Eval,
                ] {
                    assert_eq!(space_of(scene_seed(space, seed, i)), space);
                }
            }
        }
        assert_ne!(
            scene_seed(SeedSpace::Train, 1, 0),
            scene_seed(SeedSpace::Train, 1, 1)
        );
    }
}

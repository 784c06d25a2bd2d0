//! The bird's-eye camera's setup: its ground resolution, where the ego sits in the picture
//! and the palette of the map. The images are always [`IMAGE_SIZE`] pixels square (what the
//! local model reads); a second setup, never used for training, is the analogue of the
//! paper's zero-shot test on Waymo's unseen sensor configuration (issue 15, item 6).

use super::bev::IMAGE_SIZE;

/// The colours of the static map (agents keep their paint and class outline: those are
/// what the questions ask about).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Palette {
    /// Off-road ground.
    pub ground: [u8; 3],
    /// Sidewalks.
    pub sidewalk: [u8; 3],
    /// Roads and junction areas.
    pub asphalt: [u8; 3],
    /// Lane markings, stop lines, crosswalks, agents' front edges.
    pub marking: [u8; 3],
    /// The double centre line.
    pub centre_line: [u8; 3],
    /// The ego's fill.
    pub ego: [u8; 3],
}

/// One bird's-eye camera setup.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Its name in `drivelm generate --sensor` and in the split's stats.
    pub name: &'static str,
    /// Metres of ground per pixel.
    pub metres_per_pixel: f64,
    /// Pixel column of the ego's rear axle (heading up).
    pub ego_column: f64,
    /// Pixel row of the ego's rear axle.
    pub ego_row: f64,
    /// The map's colours.
    pub palette: Palette,
}

impl Sensor {
    /// The setup of every training split: 0.25 m per pixel, the ego at column 128, row 192
    /// (48 m visible ahead, 16 m behind, 32 m to each side).
    pub const DEFAULT: Sensor = Sensor {
        name: "default",
        metres_per_pixel: 0.25,
        ego_column: 128.0,
        ego_row: 192.0,
        palette: Palette {
            ground: [38, 56, 38],
            sidewalk: [140, 140, 140],
            asphalt: [62, 62, 66],
            marking: [235, 235, 235],
            centre_line: [225, 190, 40],
            ego: [0, 110, 255],
        },
    };

    /// The unseen setup: a coarser ground resolution (0.3125 m per pixel, an 80 m wide
    /// view), the ego further up the picture (column 128, row 168: 52.5 m ahead, 27.5 m
    /// behind) and another map palette (dry ground, lighter asphalt, a white centre line).
    pub const ZERO_SHOT: Sensor = Sensor {
        name: "zero-shot",
        metres_per_pixel: 0.3125,
        ego_column: 128.0,
        ego_row: 168.0,
        palette: Palette {
            ground: [92, 84, 60],
            sidewalk: [175, 168, 150],
            asphalt: [88, 86, 92],
            marking: [250, 250, 250],
            centre_line: [245, 245, 245],
            ego: [40, 80, 220],
        },
    };

    /// Every setup, by name.
    pub const ALL: [Sensor; 2] = [Sensor::DEFAULT, Sensor::ZERO_SHOT];

    /// The setup called `name`.
    pub fn by_name(name: &str) -> Option<Sensor> {
        Sensor::ALL.into_iter().find(|s| s.name == name)
    }

    /// Pixel `(column, row)` of an ego-frame point (x left-right, y ahead, metres).
    pub fn to_pixel(&self, p: [f64; 2]) -> (f64, f64) {
        (
            self.ego_column + p[0] / self.metres_per_pixel,
            self.ego_row - p[1] / self.metres_per_pixel,
        )
    }

    /// Whether an ego-frame point falls inside the picture.
    pub fn sees(&self, p: [f64; 2]) -> bool {
        let (c, r) = self.to_pixel(p);
        let n = IMAGE_SIZE as f64;
        (0.0..n).contains(&c) && (0.0..n).contains(&r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_setups_place_the_ego_and_scale_the_ground_as_documented() {
        let d = Sensor::DEFAULT;
        assert_eq!(d.to_pixel([0.0, 0.0]), (128.0, 192.0));
        assert_eq!(d.to_pixel([32.0, 48.0]), (256.0, 0.0));
        let z = Sensor::ZERO_SHOT;
        assert_eq!(z.to_pixel([0.0, 52.5]), (128.0, 0.0));
        assert_eq!(z.to_pixel([-40.0, -27.5]), (0.0, 256.0));
        // A point 50 m ahead is outside the default picture and inside the other.
        assert!(!d.sees([0.0, 50.0]) && z.sees([0.0, 50.0]));
        assert_eq!(Sensor::by_name("zero-shot"), Some(z));
        assert_eq!(Sensor::by_name("waymo"), None);
        assert_ne!(d.palette, z.palette);
    }
}

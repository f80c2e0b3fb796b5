//! Colours, qualitative palettes and continuous colour maps.

/// An 8-bit sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    pub const WHITE: Rgb = Rgb(255, 255, 255);
    pub const BLACK: Rgb = Rgb(0, 0, 0);
    pub const GREY: Rgb = Rgb(128, 128, 128);
    pub const LIGHT_GREY: Rgb = Rgb(225, 225, 225);

    /// Colour from a 0xRRGGBB literal.
    pub const fn hex(value: u32) -> Rgb {
        Rgb((value >> 16) as u8, (value >> 8) as u8, value as u8)
    }

    /// Straight-line mix: `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn mix(self, other: Rgb, t: f64) -> Rgb {
        let t = t.clamp(0.0, 1.0);
        let channel = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * t).round() as u8;
        Rgb(
            channel(self.0, other.0),
            channel(self.1, other.1),
            channel(self.2, other.2),
        )
    }
}

/// Ten well-separated colours for series and groups (the "tab10" set).
pub const QUALITATIVE: [Rgb; 10] = [
    Rgb::hex(0x1f77b4),
    Rgb::hex(0xff7f0e),
    Rgb::hex(0x2ca02c),
    Rgb::hex(0xd62728),
    Rgb::hex(0x9467bd),
    Rgb::hex(0x8c564b),
    Rgb::hex(0xe377c2),
    Rgb::hex(0x7f7f7f),
    Rgb::hex(0xbcbd22),
    Rgb::hex(0x17becf),
];

/// Two contrasting colours for alternating particle layers in flow-pattern
/// pictures: dark blue and orange.
pub const LAYERS: [Rgb; 2] = [Rgb::hex(0x1b3a8c), Rgb::hex(0xf28e1c)];

/// The `index`-th qualitative colour, cycling after ten.
pub fn qualitative(index: usize) -> Rgb {
    QUALITATIVE[index % QUALITATIVE.len()]
}

/// Continuous colour maps from `t = 0` (low) to `t = 1` (high).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ColorMap {
    /// Perceptually even dark purple → green → yellow.
    #[default]
    Viridis,
    /// Diverging blue → light grey → red, for signed quantities.
    CoolWarm,
    /// Black → white.
    Greys,
}

const VIRIDIS: [Rgb; 9] = [
    Rgb::hex(0x440154),
    Rgb::hex(0x482878),
    Rgb::hex(0x3e4989),
    Rgb::hex(0x31688e),
    Rgb::hex(0x26828e),
    Rgb::hex(0x1f9e89),
    Rgb::hex(0x35b779),
    Rgb::hex(0x6ece58),
    Rgb::hex(0xfde725),
];
const COOL_WARM: [Rgb; 3] = [Rgb(59, 76, 192), Rgb(221, 221, 221), Rgb(180, 4, 38)];
const GREYS: [Rgb; 2] = [Rgb::BLACK, Rgb::WHITE];

impl ColorMap {
    /// Colour at `t`, clamped to [0, 1]; NaN gives the low end.
    pub fn at(self, t: f64) -> Rgb {
        let stops: &[Rgb] = match self {
            ColorMap::Viridis => &VIRIDIS,
            ColorMap::CoolWarm => &COOL_WARM,
            ColorMap::Greys => &GREYS,
        };
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
        let position = t * (stops.len() - 1) as f64;
        let below = (position.floor() as usize).min(stops.len() - 2);
        stops[below].mix(stops[below + 1], position - below as f64)
    }
}

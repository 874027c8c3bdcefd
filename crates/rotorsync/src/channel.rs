//! The four consensus channels of the paper — x, y, altitude h = −z and yaw
//! ψ (Sections 3.3–3.4, Eqs. 26, 29, 32) — as a type, with the one table of
//! their names used by metrics, trace columns, plots and reports.

use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};
use std::ops::{Index, IndexMut};

/// A consensus channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// Inertial x [m].
    X,
    /// Inertial y [m].
    Y,
    /// Altitude h = −z [m] (the paper's "z" references, PAPER-NOTES "Frames").
    Altitude,
    /// Yaw ψ [rad].
    Psi,
}

/// One row of the name table.
struct Names {
    /// Key in files: trace columns, `summary.json`, metric paths.
    name: &'static str,
    /// The paper's symbol (Eq. 33's κ ∈ {x, y, h, ψ}), ASCII.
    symbol: &'static str,
    /// Trace column of the channel's target (leader reference or follower
    /// consensus target).
    reference: &'static str,
    /// Axis label for plots.
    label: &'static str,
}

const NAMES: [Names; 4] = [
    Names {
        name: "x",
        symbol: "x",
        reference: "x_ref",
        label: "x [m]",
    },
    Names {
        name: "y",
        symbol: "y",
        reference: "y_ref",
        label: "y [m]",
    },
    Names {
        name: "altitude",
        symbol: "h",
        reference: "altitude_ref",
        label: "altitude h = −z [m]",
    },
    Names {
        name: "psi",
        symbol: "psi",
        reference: "psi_ref",
        label: "ψ [rad]",
    },
];

impl Channel {
    /// All channels in the paper's order (the column order of Table 8).
    pub const ALL: [Channel; 4] = [Channel::X, Channel::Y, Channel::Altitude, Channel::Psi];

    /// Position in [`Channel::ALL`] (and in every `[_; 4]` per-channel array).
    #[inline]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The channel at position `i` of [`Channel::ALL`].
    pub const fn from_index(i: usize) -> Channel {
        Channel::ALL[i]
    }

    /// Key in files: `x`, `y`, `altitude`, `psi`.
    pub const fn name(self) -> &'static str {
        NAMES[self.index()].name
    }

    /// The paper's symbol: `x`, `y`, `h`, `psi`.
    pub const fn symbol(self) -> &'static str {
        NAMES[self.index()].symbol
    }

    /// Trace column suffix of the channel's target: `x_ref`, …, `psi_ref`.
    pub const fn reference_column(self) -> &'static str {
        NAMES[self.index()].reference
    }

    /// Axis label for plots, with the unit.
    pub const fn label(self) -> &'static str {
        NAMES[self.index()].label
    }

    /// The channel named `name` (a file key, [`Channel::name`]).
    pub fn from_name(name: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The file keys of all channels, in order.
    pub fn names() -> [&'static str; 4] {
        Channel::ALL.map(Channel::name)
    }
}

impl std::fmt::Display for Channel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One value per channel, indexed by [`Channel`]; serialised as a map from
/// channel name to value.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PerChannel<T>(pub [T; 4]);

impl<T> PerChannel<T> {
    /// Builds from a function of the channel.
    pub fn from_fn(mut f: impl FnMut(Channel) -> T) -> Self {
        PerChannel(std::array::from_fn(|i| f(Channel::from_index(i))))
    }

    /// `(channel, value)` pairs in channel order.
    pub fn iter(&self) -> impl Iterator<Item = (Channel, &T)> {
        Channel::ALL.into_iter().zip(self.0.iter())
    }
}

impl<T> Index<Channel> for PerChannel<T> {
    type Output = T;
    #[inline]
    fn index(&self, c: Channel) -> &T {
        &self.0[c.index()]
    }
}

impl<T> IndexMut<Channel> for PerChannel<T> {
    #[inline]
    fn index_mut(&mut self, c: Channel) -> &mut T {
        &mut self.0[c.index()]
    }
}

impl<T: Serialize> Serialize for PerChannel<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(4))?;
        for (c, v) in self.iter() {
            m.serialize_entry(c.name(), v)?;
        }
        m.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_index_matches_order() {
        for (i, c) in Channel::ALL.into_iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(Channel::from_index(i), c);
            assert_eq!(Channel::from_name(c.name()), Some(c));
            assert_eq!(c.reference_column(), format!("{}_ref", c.name()));
        }
        assert_eq!(Channel::names(), ["x", "y", "altitude", "psi"]);
        assert_eq!(Channel::Altitude.symbol(), "h");
        assert_eq!(Channel::from_name("h"), None);
    }

    #[test]
    fn per_channel_serialises_as_a_map_by_name() {
        let p = PerChannel::from_fn(|c| c.index() as f64);
        let v = serde_json::to_value(p).unwrap();
        assert_eq!(
            v,
            serde_json::json!({"x": 0.0, "y": 1.0, "altitude": 2.0, "psi": 3.0})
        );
        assert_eq!(p[Channel::Psi], 3.0);
    }
}

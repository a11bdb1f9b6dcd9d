//! DMControl-GB's test settings (Hansen & Wang 2021) as one mode per env: what the scene's
//! colours are and whether background clips play behind the green screen.

use crate::dmc::SceneColors;
use serde::{Deserialize, Serialize};

/// One of DMControl-GB's five settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistractionMode {
    /// dm_control's own scene (what agents train on in Fig. 8).
    #[default]
    Train,
    /// Small colour changes of sky, floor and agent, drawn anew each episode.
    ColorEasy,
    /// Arbitrary colours of sky, floor and agent, drawn anew each episode.
    ColorHard,
    /// A background clip behind the agent (the sky keyed out), 10 clips.
    VideoEasy,
    /// A background clip replacing sky and floor, 100 clips.
    VideoHard,
}

impl DistractionMode {
    /// Every mode, in DMControl-GB's order.
    pub const ALL: [Self; 5] = [
        Self::Train,
        Self::ColorEasy,
        Self::ColorHard,
        Self::VideoEasy,
        Self::VideoHard,
    ];

    /// The mode's name in configs and logs (`video-hard`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::ColorEasy => "color-easy",
            Self::ColorHard => "color-hard",
            Self::VideoEasy => "video-easy",
            Self::VideoHard => "video-hard",
        }
    }

    /// The mode named `name` (the names of [`name`](Self::name)).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The scene colours of the mode, the colour stream seeded by `seed` (the run seed).
    pub fn scene_colors(self, seed: u64) -> SceneColors {
        match self {
            Self::Train => SceneColors::Dmc,
            Self::ColorEasy => SceneColors::Random { hard: false, seed },
            Self::ColorHard => SceneColors::Random { hard: true, seed },
            Self::VideoEasy => SceneColors::GreenScreen { floor: false },
            Self::VideoHard => SceneColors::GreenScreen { floor: true },
        }
    }

    /// The mode's clip folder in DMControl-GB's data layout and its clip count, for the
    /// video modes.
    pub fn clips(self) -> Option<(&'static str, usize)> {
        match self {
            Self::VideoEasy => Some(("video_easy", 10)),
            Self::VideoHard => Some(("video_hard", 100)),
            _ => None,
        }
    }
}

impl std::fmt::Display for DistractionMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_match_serde() {
        for m in DistractionMode::ALL {
            assert_eq!(DistractionMode::from_name(m.name()), Some(m));
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.name()));
        }
        assert_eq!(DistractionMode::from_name("video_hard"), None);
    }
}
